// svla HAL — JPEG frames from a DDS sensor_msgs/CompressedImage topic (a ROS 2 camera driver's
// image_transport "compressed" output, or svla's own camera publisher).
//
// The Fast DDS listener thread checks each image (format, size against the frame buffers, JPEG
// structure) and copies it into the back slot of a LatestValue triple buffer of preallocated frames;
// a bad image is handed off as an error in its slot, so newest() reports it once, clearly, and the
// next good frame replaces it. Only available when svla is built with DDS (SVLA_DDS=1).
#pragma once

#include <atomic>
#include <memory>
#include <string>

#include "hal/camera/frame.h"
#include "kernels/base/latest_value.h"
#include "hal/dds/messages.h"

namespace svla::hal::camera {

class DdsImageSource : public FrameSource {
public:
    // Subscribes `topic` (e.g. hal::dds::kFrontCameraTopic) with ROS 2's sensor-data QoS by default
    // (BEST_EFFORT: a camera should drop frames, not queue them). max_frame_bytes sizes the buffers.
    static Result<std::unique_ptr<DdsImageSource>> create(dds::Participant& participant, const std::string& topic,
                                                          std::size_t max_frame_bytes,
                                                          dds::QosProfile qos = dds::QosProfile::kSensorData);

    Result<bool> newest(Frame* out, std::int64_t now_ns) override;
    const char* name() const override { return topic_.c_str(); }
    std::uint64_t received() const { return received_.load(); }
    std::uint64_t rejected() const { return rejected_.load(); }
    int matched_writers() const { return subscriber_->matched_writers(); }

private:
    struct Slot {
        Frame frame;
        Status status;  // an error: the image that arrived was refused
    };
    DdsImageSource() = default;
    void on_image(const dds::CompressedImageMsg& image);

    std::string topic_;
    svla::LatestValue<Slot> latest_;
    std::unique_ptr<dds::Subscriber<dds::CompressedImageType>> subscriber_;
    std::atomic<std::uint64_t> received_{0}, rejected_{0};
    std::uint64_t sequence_ = 0;  // listener thread
};

}  // namespace svla::hal::camera
