#include "hal/canopen/cia301.h"

namespace svla::hal::canopen {

const char* nmt_state_name(NmtState s) {
    switch (s) {
        case NmtState::kInitializing: return "initializing (boot-up)";
        case NmtState::kStopped: return "stopped";
        case NmtState::kOperational: return "operational";
        case NmtState::kPreOperational: return "pre-operational";
        case NmtState::kUnknown: return "unknown";
    }
    return "invalid";
}

const char* sdo_abort_text(uint32_t code) {
    switch (static_cast<SdoAbort>(code)) {
        case SdoAbort::kNone: return "no abort";
        case SdoAbort::kToggleBit: return "toggle bit not alternated";
        case SdoAbort::kTimeout: return "SDO protocol timed out";
        case SdoAbort::kCommand: return "command specifier not valid or unknown";
        case SdoAbort::kOutOfMemory: return "out of memory";
        case SdoAbort::kUnsupportedAccess: return "unsupported access to an object";
        case SdoAbort::kWriteOnly: return "attempt to read a write only object";
        case SdoAbort::kReadOnly: return "attempt to write a read only object";
        case SdoAbort::kNotExist: return "object does not exist in the object dictionary";
        case SdoAbort::kNoMap: return "object cannot be mapped to the PDO";
        case SdoAbort::kMapLength: return "number and length of objects to be mapped exceeds PDO length";
        case SdoAbort::kParameterIncompatible: return "general parameter incompatibility";
        case SdoAbort::kDeviceIncompatible: return "general internal incompatibility in the device";
        case SdoAbort::kHardware: return "access failed due to a hardware error";
        case SdoAbort::kTypeMismatch: return "data type does not match, length of service parameter does not match";
        case SdoAbort::kDataLong: return "data type does not match, length of service parameter too high";
        case SdoAbort::kDataShort: return "data type does not match, length of service parameter too low";
        case SdoAbort::kSubUnknown: return "sub-index does not exist";
        case SdoAbort::kInvalidValue: return "invalid value for parameter";
        case SdoAbort::kValueHigh: return "value of parameter written too high";
        case SdoAbort::kValueLow: return "value of parameter written too low";
        case SdoAbort::kMaxLessMin: return "maximum value is less than minimum value";
        case SdoAbort::kNoResource: return "resource not available: SDO connection";
        case SdoAbort::kGeneral: return "general error";
        case SdoAbort::kDataTransfer: return "data cannot be transferred or stored to the application";
        case SdoAbort::kDataLocalControl: return "data cannot be transferred or stored because of local control";
        case SdoAbort::kDataDeviceState: return "data cannot be transferred or stored because of the present device state";
        case SdoAbort::kNoObjectDictionary: return "object dictionary not present";
        case SdoAbort::kNoData: return "no data available";
    }
    return "unknown abort code";
}

const char* emcy_code_text(uint16_t code) {
    switch (code) {
        case emcy::kNoError: return "error reset / no error";
        case emcy::kCanOverrun: return "CAN overrun (objects lost)";
        case emcy::kCanPassive: return "CAN in error passive mode";
        case emcy::kHeartbeat: return "life guard or heartbeat error";
        case emcy::kBusOffRecovered: return "recovered from bus off";
        case emcy::kPdoLength: return "PDO not processed due to length error";
        case emcy::kSyncDataLength: return "unexpected SYNC data length";
        case emcy::kRpdoTimeout: return "RPDO timeout";
        case emcy::kFollowingError: return "following error";
        case emcy::kSoftwarePositionLimit: return "software position limit";
        default: break;
    }
    switch (code & 0xFF00) {
        case 0x1000: return "generic error";
        case 0x2000: case 0x2100: case 0x2200: case 0x2300: return "current";
        case 0x3000: case 0x3100: case 0x3200: case 0x3300: return "voltage";
        case 0x4000: case 0x4100: case 0x4200: return "temperature";
        case 0x5000: return "device hardware";
        case 0x6000: case 0x6100: case 0x6200: case 0x6300: return "device software";
        case 0x7000: return "additional modules";
        case 0x8000: case 0x8100: case 0x8200: return "monitoring / communication";
        case 0x8600: case 0x8A00: return "positioning controller";
        case 0x9000: return "external error";
        case 0xF000: return "additional functions";
        case 0xFF00: return "device specific";
        default: return "unknown";
    }
}

}  // namespace svla::hal::canopen
