// svla executive — the planner's foresight on DDS: rt/svla/foresight, sensor_msgs/CompressedImage.
// See planner_worker.h. Runs on the planner's thread, never in the control loop.
#include <chrono>

#include "firmware/planner_worker.h"
#include "hal/dds/messages.h"
#include "hal/dds/names.h"
#include "hal/dds/participant.h"
#include "hal/dds/topic.h"

namespace svla::firmware {
namespace {

using namespace hal::dds;

class DdsForesightSink final : public ForesightSink {
public:
    Status init(Participant& p) {
        SVLA_ASSIGN_OR_RETURN(publisher_, Publisher<CompressedImageType>::create(p, kForesightTopic, QosProfile::kLatched));
        Reserve<CompressedImageMsg>::reserve(msg_);
        msg_.format_("jpeg");
        msg_.header_().frame_id_("svla_foresight");
        return Status();
    }
    Status publish(const std::uint8_t* jpeg, std::size_t bytes, std::uint64_t, int) override {
        if (bytes > kDefaultMaxImageBytes)
            return Error::make(ErrorCode::kOutOfMemory, "foresight JPEG of %zu bytes is more than a CompressedImage carries (%zu)", bytes,
                               kDefaultMaxImageBytes);
        msg_.header_().stamp_(to_ros_time(std::chrono::system_clock::now()));
        msg_.data_().assign(jpeg, jpeg + bytes);  // within the reserved capacity
        return publisher_->write(msg_);
    }

private:
    std::unique_ptr<Publisher<CompressedImageType>> publisher_;
    CompressedImageMsg msg_;
};

}  // namespace

Result<std::unique_ptr<ForesightSink>> create_dds_foresight_sink(Participant& participant) {
    std::unique_ptr<DdsForesightSink> s(new DdsForesightSink());
    SVLA_TRY(s->init(participant));
    return std::unique_ptr<ForesightSink>(std::move(s));
}

}  // namespace svla::firmware
