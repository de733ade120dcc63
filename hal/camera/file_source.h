// svla HAL — JPEG frame sources from files: a list of files in order, and a directory replayed at a
// frame rate (e.g. tests/data/bridge_v1_octo_debug/frames/<episode>/, as a camera would deliver it).
#pragma once

#include <string>
#include <vector>

#include "hal/camera/frame.h"

namespace svla::hal::camera {

// Reads one JPEG file into `out` (no allocation): kNotFound if missing, kOutOfMemory if it is larger
// than out's capacity (checked before reading), kCorrupt if it is not a JPEG, kIo otherwise.
Status read_jpeg_file(const std::string& path, Frame* out);

// The files in the order given, one per 1/fps from the first newest() call (fps = 0: each call the
// next one), stamped with the caller's now_ns. After the last: kNotFound ("end of the list"), or the
// first again with loop = true.
class FileListSource : public FrameSource {
public:
    FileListSource(std::vector<std::string> paths, bool loop = false, double fps = 0);
    Result<bool> newest(Frame* out, std::int64_t now_ns) override;
    const char* name() const override { return "file list"; }
    std::size_t position() const { return next_; }

private:
    std::vector<std::string> paths_;
    bool loop_;
    std::int64_t period_ns_;  // 0: unpaced
    bool started_ = false;
    std::int64_t next_due_ns_ = 0;
    std::size_t next_ = 0;
    std::uint64_t sequence_ = 0;
};

// A directory of *.jpg / *.jpeg files, in name order, replayed at `fps` from the first newest()
// call: at time t the current frame is floor(t·fps). newest() skips frames the caller was too slow
// for (newest-frame semantics) and returns false until the next frame is due. stamp_ns is the frame's
// scheduled time. At the end it holds the last frame (false) or, with loop = true, starts again.
class DirectoryReplaySource : public FrameSource {
public:
    static Result<std::unique_ptr<DirectoryReplaySource>> open(const std::string& directory, double fps, bool loop = false);

    Result<bool> newest(Frame* out, std::int64_t now_ns) override;
    const char* name() const override { return directory_.c_str(); }
    std::size_t frame_count() const { return paths_.size(); }
    std::uint64_t skipped() const { return skipped_; }
    const std::vector<std::string>& paths() const { return paths_; }  // the files, in name order

private:
    DirectoryReplaySource() = default;
    std::string directory_;
    std::vector<std::string> paths_;
    double fps_ = 0;
    bool loop_ = false;
    bool started_ = false;
    std::int64_t start_ns_ = 0;
    std::int64_t last_index_ = -1;
    std::uint64_t skipped_ = 0;
};

std::int64_t steady_now_ns();

}  // namespace svla::hal::camera
