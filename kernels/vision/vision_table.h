// svla kernels — how the vision kernels join the dispatch tables (called from kernels/dispatch.cpp).
#pragma once

#include "kernels/kernels.h"

namespace svla::kernels {

// The reference entries, into the table every ISA starts from.
void add_vision_ref(Table* t);
// The variants this build has for `isa`; false when it has none (the table keeps the references).
bool add_vision_variants(Isa isa, Table* t);

}  // namespace svla::kernels
