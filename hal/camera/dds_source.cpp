// svla HAL — DDS CompressedImage frame source. See dds_source.h.
#include "hal/camera/dds_source.h"

#include <chrono>
#include <cstring>

#include "hal/camera/file_source.h"

namespace svla::hal::camera {

Result<std::unique_ptr<DdsImageSource>> DdsImageSource::create(dds::Participant& participant, const std::string& topic,
                                                               std::size_t max_frame_bytes, dds::QosProfile qos) {
    std::unique_ptr<DdsImageSource> s(new DdsImageSource());
    s->topic_ = topic;
    for (Slot& slot : s->latest_.slots()) slot.frame.reserve(max_frame_bytes);
    DdsImageSource* self = s.get();
    SVLA_ASSIGN_OR_RETURN(s->subscriber_,
                          dds::Subscriber<dds::CompressedImageType>::create(
                              participant, topic, qos,
                              [self](const dds::CompressedImageMsg& m, const dds::fdds::SampleInfo&) { self->on_image(m); }));
    return s;
}

void DdsImageSource::on_image(const dds::CompressedImageMsg& image) {
    received_.fetch_add(1);
    Slot& slot = latest_.back();
    Frame& f = slot.frame;
    slot.status = Status();
    const char* format = image.format_().c_str();  // bounded (string<64>): a fixed_string
    // image_transport writes "jpeg" or "<encoding>; jpeg compressed <encoding>" (sensor_msgs/CompressedImage).
    if (!std::strstr(format, "jpeg") && !std::strstr(format, "jpg")) {
        slot.status = Error::make(ErrorCode::kUnsupported, "camera topic '%s': image format '%.40s' is not JPEG", topic_.c_str(),
                                  format);
    } else {
        slot.status = f.assign(image.data_().data(), image.data_().size(), topic_.c_str());
        if (slot.status.ok()) {
            auto header = check_jpeg(f.data(), f.size());
            if (header.ok()) {
                f.info.width = header->width;
                f.info.height = header->height;
                f.info.components = header->components;
            } else {
                slot.status = header.error().with_context("camera topic '%s'", topic_.c_str());
            }
        }
    }
    if (!slot.status.ok()) {
        f.set_size(0);
        rejected_.fetch_add(1);
    }
    f.info.sequence = ++sequence_;
    const auto& stamp = image.header_().stamp_();
    f.info.stamp_ns = static_cast<std::int64_t>(stamp.sec_()) * 1000000000 + stamp.nanosec_();
    f.info.arrival_ns = steady_now_ns();
    latest_.publish();
}

Result<bool> DdsImageSource::newest(Frame* out, std::int64_t) {  // live: the listener stamps arrival
    const Slot* slot = latest_.take();
    if (!slot) return false;
    if (!slot->status.ok()) return slot->status.error();
    SVLA_TRY(out->assign(slot->frame.data(), slot->frame.size(), slot->frame.info.origin));
    out->info = slot->frame.info;
    return true;
}

}  // namespace svla::hal::camera
