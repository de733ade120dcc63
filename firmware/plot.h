// svla executive — SVG plots of an svla-run trace (trace.h), for a person to read after a run:
//   joints.svg        each joint: commanded (solid) and measured (dashed) position over time, the
//                     executive's state as a coloured band, policy events as marks
//   end_effector.svg  TCP x, y, z commanded and measured with the workspace box limits, and the gripper
//   tracking.svg      the largest joint tracking error |q_cmd − q_meas| and the chunk/step events
// Plain SVG 1.1, no script, no external fonts. Used by `svla-run --plot TRACE --out DIR` and at the
// end of a run with observability.plots set.
#pragma once

#include <string>
#include <vector>

#include "kernels/base/status.h"

namespace svla::firmware {

// Writes the plots into `out_dir` (created if missing); returns their paths.
Result<std::vector<std::string>> render_trace_plots(const std::string& trace_csv, const std::string& out_dir);

}  // namespace svla::firmware
