// svla executive — camera input. See camera_input.h.
#include "firmware/camera_input.h"

#include <cstdio>

#ifndef SVLA_NO_DDS
#include "hal/camera/dds_source.h"
#endif

namespace svla::firmware {

Result<std::unique_ptr<CameraInput>> CameraInput::create(const ExecutiveConfig& c, hal::dds::Participant* dds) {
    std::unique_ptr<CameraInput> in(new CameraInput());
    if (c.cameras.size() > static_cast<std::size_t>(kMaxViews))
        return Error::make(ErrorCode::kInvalidArgument, "cameras: at most %d", kMaxViews);
    in->n_ = static_cast<int>(c.cameras.size());
    for (int i = 0; i < in->n_; ++i) {
        const CameraConfig& cam = c.cameras[i];
        std::snprintf(in->names_[i], sizeof in->names_[i], "%s", cam.name);
        switch (cam.kind) {
            case CameraKind::kFiles:
                // Per step: unpaced (each newest() call the next file), called only when asked for.
                in->sources_[i] = std::make_unique<hal::camera::FileListSource>(cam.files, cam.loop, cam.advance_per_step ? 0 : cam.fps);
                break;
            case CameraKind::kDirectory: {
                auto s = hal::camera::DirectoryReplaySource::open(cam.path, cam.fps, cam.loop);
                if (!s.ok()) return s.error().with_context("camera '%s'", cam.name);
                if (cam.advance_per_step)
                    in->sources_[i] = std::make_unique<hal::camera::FileListSource>((*s)->paths(), cam.loop, 0);
                else
                    in->sources_[i] = std::move(*s);
                break;
            }
            case CameraKind::kDds: {
#ifndef SVLA_NO_DDS
                if (!dds) return Error::make(ErrorCode::kInvalidArgument, "camera '%s': a DDS topic needs dds.enabled: true", cam.name);
                auto s = hal::camera::DdsImageSource::create(*dds, cam.topic, c.frame_bytes);
                if (!s.ok()) return s.error().with_context("camera '%s'", cam.name);
                in->sources_[i] = std::move(*s);
#else
                (void)dds;
                return Error::make(ErrorCode::kUnsupported, "camera '%s': this svla-run was built without DDS (SVLA_DDS=0)", cam.name);
#endif
                break;
            }
        }
        in->current_[i].reserve(c.frame_bytes);
        in->per_step_[i] = cam.advance_per_step && cam.kind != CameraKind::kDds;
        in->any_per_step_ = in->any_per_step_ || in->per_step_[i];
    }
    for (FrameSet& set : in->frames_.slots()) set.reserve(in->n_, c.frame_bytes);
    if (c.planner) {
        in->planner_frames_ = std::make_unique<svla::LatestValue<FrameSet>>();
        for (FrameSet& set : in->planner_frames_->slots()) set.reserve(in->n_, c.frame_bytes);
    }
    return in;
}

namespace {

// A frame cut short in transfer (fault injection): the structural JPEG check refuses it.
Result<bool> corrupted(hal::camera::Frame& f) {
    f.set_size(f.size() / 2);
    Result<hal::camera::JpegHeader> check = hal::camera::check_jpeg(f.data(), f.size());
    if (!check.ok()) return check.error().with_context("camera frame %s (cut short by the fault schedule)", f.info.origin);
    return true;
}

}  // namespace

void CameraInput::poll(std::int64_t now) {
    bool changed = false;
    const std::uint64_t wanted = frames_wanted_.load(std::memory_order_acquire);
    for (int i = 0; i < n_; ++i) {
        if (per_step_[i] && delivered_[i] >= wanted) continue;  // the policy has not asked for the next one
        Result<bool> got = sources_[i]->newest(&current_[i], now);
        if (per_step_[i]) ++delivered_[i];  // a file or the end of the list: this request is answered
        if (got.ok() && *got && corrupt_frames_.load(std::memory_order_acquire)) got = corrupted(current_[i]);
        if (!got.ok()) {
            // Report each distinct error once (a list that ended stays ended).
            if (status_[i].ok() || status_[i].code() != got.error().code() || std::strcmp(status_[i].message(), got.message()) != 0) {
                status_[i] = got.error();
                have_[i] = false;
                ++stats_.errors[i];
                changed = true;
            }
            continue;
        }
        if (!*got) continue;
        status_[i] = Status();
        have_[i] = true;
        ++stats_.frames[i];
        changed = true;
    }
    if (!changed) return;
    const std::uint64_t id = next_set_id_++;
    fill(frames_.back(), id);
    ++stats_.sets;
    frames_.publish();
    if (planner_frames_) {  // the planner's own copy: a LatestValue has one consumer
        fill(planner_frames_->back(), id);
        planner_frames_->publish();
    }
}

void CameraInput::fill(FrameSet& set, std::uint64_t id) {
    set.id = id;
    set.oldest_arrival_ns = 0;
    set.oldest_view = -1;
    for (int i = 0; i < n_; ++i) {
        set.status[i] = status_[i];
        set.names[i] = names_[i];
        if (have_[i]) {
            (void)set.views[i].assign(current_[i].data(), current_[i].size(), current_[i].info.origin);
            set.views[i].info = current_[i].info;
            if (set.oldest_view < 0 || current_[i].info.arrival_ns < set.oldest_arrival_ns) {
                set.oldest_arrival_ns = current_[i].info.arrival_ns;
                set.oldest_view = i;
            }
        } else {
            set.views[i].set_size(0);
            if (status_[i].ok()) set.status[i] = Error::make(ErrorCode::kNotFound, "camera '%s': no frame yet", names_[i]);
        }
    }
}

}  // namespace svla::firmware
