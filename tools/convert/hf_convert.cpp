#include "tools/convert/convert.h"
namespace svla::tools {
Status convert_hf(const std::string&, const std::string&, const ConvertOptions&) {
    return Error::make(ErrorCode::kUnsupported, "--hf is not built yet");
}
}  // namespace svla::tools
