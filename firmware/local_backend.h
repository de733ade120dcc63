// svla executive — the local policy backend: the runtime StructVLA Policy (runtime/policy.h) on this
// computer, fed the camera views in the model's view order. Built when the tree has runtime/policy.h;
// otherwise create_local_backend() says that this build has none.
#pragma once

#include <memory>

#include "firmware/config.h"
#include "firmware/policy_backend.h"

namespace svla::firmware {

// Loads the model image (start-up: everything the step needs is reserved here). With
// action.convention: from_model, `convention` is set from the image's profile (bridge, libero).
// policy.decoding auto: StructVLA's reference decoding, or — for a synthetic (random-weight) image
// only — the grammar-constrained decoding that always yields a decodable chunk.
Result<std::unique_ptr<PolicyBackend>> create_local_backend(const ExecutiveConfig& c, ActionConvention* convention);

// True when this build has the runtime Policy.
bool local_backend_available();

}  // namespace svla::firmware
