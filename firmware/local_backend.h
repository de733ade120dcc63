// svla executive — the local policy backend: the runtime StructVLA Policy (runtime/policy.h) on this
// computer, fed the camera views in the model's view order.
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

}  // namespace svla::firmware
