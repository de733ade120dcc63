// svla HAL — CiA 301 names and numbers: the predefined connection set, NMT, SDO, PDO, EMCY.
//
// Names follow the standard as CANopenNode spells it (301/CO_driver.h, CO_NMT_Heartbeat.h,
// CO_SDOserver.h, CO_Emergency.h, CO_PDO.h); see docs/robot-io.md §2.1.
#pragma once

#include <cstdint>

namespace svla::hal::canopen {

constexpr int kMaxNodeId = 127;

// COB-ID bases of the predefined connection set (CO_Default_CAN_ID_t); + node id where per node.
namespace cob {
constexpr uint16_t kNmt = 0x000;
constexpr uint16_t kSync = 0x080;
constexpr uint16_t kEmcy = 0x080;   // + node
constexpr uint16_t kTime = 0x100;
constexpr uint16_t kTpdo1 = 0x180;  // node → master; TPDOn = 0x180 + 0x100·(n−1) + node
constexpr uint16_t kRpdo1 = 0x200;  // master → node; RPDOn = 0x200 + 0x100·(n−1) + node
constexpr uint16_t kSdoTx = 0x580;  // server → client (responses)
constexpr uint16_t kSdoRx = 0x600;  // client → server (requests)
constexpr uint16_t kHeartbeat = 0x700;
constexpr uint16_t tpdo(int n, int node) { return static_cast<uint16_t>(kTpdo1 + 0x100 * (n - 1) + node); }
constexpr uint16_t rpdo(int n, int node) { return static_cast<uint16_t>(kRpdo1 + 0x100 * (n - 1) + node); }
}  // namespace cob

// NMT commands (CO_NMT_command_t), byte 0 of the NMT frame; byte 1 is the node id (0 = all).
enum class NmtCommand : uint8_t {
    kStart = 0x01,
    kStop = 0x02,
    kEnterPreOperational = 0x80,
    kResetNode = 0x81,
    kResetCommunication = 0x82,
};

// NMT states as the heartbeat byte carries them (CO_NMT_internalState_t).
enum class NmtState : uint8_t {
    kInitializing = 0x00,  // only in the boot-up message
    kStopped = 0x04,
    kOperational = 0x05,
    kPreOperational = 0x7F,
    kUnknown = 0xFF,       // not a wire value: nothing heard
};
const char* nmt_state_name(NmtState s);

// Communication objects of the object dictionary.
namespace od {
constexpr uint16_t kDeviceType = 0x1000;
constexpr uint16_t kErrorRegister = 0x1001;
constexpr uint16_t kCobIdSync = 0x1005;
constexpr uint16_t kCommunicationCyclePeriod = 0x1006;  // [µs]
constexpr uint16_t kManufacturerDeviceName = 0x1008;
constexpr uint16_t kCobIdEmcy = 0x1014;
constexpr uint16_t kConsumerHeartbeatTime = 0x1016;  // sub n: (node << 16) | time_ms
constexpr uint16_t kProducerHeartbeatTime = 0x1017;  // [ms]
constexpr uint16_t kIdentity = 0x1018;               // 1 vendor, 2 product, 3 revision, 4 serial
constexpr uint16_t kRpdoCommunication = 0x1400;      // + n−1: sub1 COB-ID, sub2 transmission type
constexpr uint16_t kRpdoMapping = 0x1600;            // + n−1: sub0 count, sub1..8 entries
constexpr uint16_t kTpdoCommunication = 0x1800;
constexpr uint16_t kTpdoMapping = 0x1A00;
}  // namespace od

// PDO communication parameter bits (CO_PDO.h).
constexpr uint32_t kPdoCobIdInvalid = 0x80000000u;  // bit 31: PDO does not exist / not valid
constexpr uint8_t kPdoTransmissionSyncAcyclic = 0x00;
constexpr uint8_t kPdoTransmissionSyncMax = 0xF0;     // 1..240: every n-th SYNC
constexpr uint8_t kPdoTransmissionEventManufacturer = 0xFE;
constexpr uint8_t kPdoTransmissionEventProfile = 0xFF;
constexpr int kMaxPdos = 4;          // per direction in the predefined set
constexpr int kMaxMappedObjects = 8;

// A mapping entry as 0x1600/0x1A00 subs hold it: index << 16 | sub << 8 | bit length.
constexpr uint32_t pdo_map_entry(uint16_t index, uint8_t sub, uint8_t bits) {
    return static_cast<uint32_t>(index) << 16 | static_cast<uint32_t>(sub) << 8 | bits;
}

// SDO command specifiers (byte 0), CiA 301 §7.2.4.3 as CO_SDOserver.h quotes it.
namespace sdo {
constexpr uint8_t kCcsDownloadSegment = 0x00;   // 000t nnnc
constexpr uint8_t kCcsDownloadInitiate = 0x20;  // 0010 nnes
constexpr uint8_t kCcsUploadInitiate = 0x40;    // 0100 0000
constexpr uint8_t kCcsUploadSegment = 0x60;     // 011t 0000
constexpr uint8_t kCsAbort = 0x80;
constexpr uint8_t kScsUploadSegment = 0x00;     // 000t nnnc
constexpr uint8_t kScsDownloadSegment = 0x20;   // 001t 0000
constexpr uint8_t kScsUploadInitiate = 0x40;    // 0100 nnes
constexpr uint8_t kScsDownloadInitiate = 0x60;  // 0110 0000
constexpr uint8_t kCsMask = 0xE0;
constexpr uint8_t kToggle = 0x10;
constexpr uint8_t kExpedited = 0x02;
constexpr uint8_t kSizeIndicated = 0x01;
constexpr uint8_t kLastSegment = 0x01;
constexpr int kSegmentBytes = 7;
}  // namespace sdo

// SDO abort codes (CO_SDO_abortCode_t).
enum class SdoAbort : uint32_t {
    kNone = 0x00000000,
    kToggleBit = 0x05030000,
    kTimeout = 0x05040000,
    kCommand = 0x05040001,
    kOutOfMemory = 0x05040005,
    kUnsupportedAccess = 0x06010000,
    kWriteOnly = 0x06010001,
    kReadOnly = 0x06010002,
    kNotExist = 0x06020000,
    kNoMap = 0x06040041,
    kMapLength = 0x06040042,
    kParameterIncompatible = 0x06040043,
    kDeviceIncompatible = 0x06040047,
    kHardware = 0x06060000,
    kTypeMismatch = 0x06070010,
    kDataLong = 0x06070012,
    kDataShort = 0x06070013,
    kSubUnknown = 0x06090011,
    kInvalidValue = 0x06090030,
    kValueHigh = 0x06090031,
    kValueLow = 0x06090032,
    kMaxLessMin = 0x06090036,
    kNoResource = 0x060A0023,
    kGeneral = 0x08000000,
    kDataTransfer = 0x08000020,
    kDataLocalControl = 0x08000021,
    kDataDeviceState = 0x08000022,
    kNoObjectDictionary = 0x08000023,
    kNoData = 0x08000024,
};
const char* sdo_abort_text(uint32_t code);

// EMCY error codes (CO_EM_errorCode_t) and error register bits (CO_errorRegister_t).
namespace emcy {
constexpr uint16_t kNoError = 0x0000;
constexpr uint16_t kGeneric = 0x1000;
constexpr uint16_t kCurrent = 0x2000;
constexpr uint16_t kVoltage = 0x3000;
constexpr uint16_t kTemperature = 0x4000;
constexpr uint16_t kHardware = 0x5000;
constexpr uint16_t kCommunication = 0x8100;
constexpr uint16_t kCanOverrun = 0x8110;
constexpr uint16_t kCanPassive = 0x8120;
constexpr uint16_t kHeartbeat = 0x8130;
constexpr uint16_t kBusOffRecovered = 0x8140;
constexpr uint16_t kPdoLength = 0x8210;
constexpr uint16_t kSyncDataLength = 0x8240;
constexpr uint16_t kRpdoTimeout = 0x8250;
// CiA 402 drive codes as drive vendors' tables give them (not in CANopenNode, which is 301-only).
constexpr uint16_t kFollowingError = 0x8611;
constexpr uint16_t kSoftwarePositionLimit = 0x8A82;

constexpr uint8_t kRegGeneric = 0x01;
constexpr uint8_t kRegCurrent = 0x02;
constexpr uint8_t kRegVoltage = 0x04;
constexpr uint8_t kRegTemperature = 0x08;
constexpr uint8_t kRegCommunication = 0x10;
constexpr uint8_t kRegDeviceProfile = 0x20;
constexpr uint8_t kRegManufacturer = 0x80;
}  // namespace emcy
const char* emcy_code_text(uint16_t code);

}  // namespace svla::hal::canopen
