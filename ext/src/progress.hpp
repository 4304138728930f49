// The progress bar of simulate(..., progress=True) for the compiled loop: the caller passes
// the bar's update method and the chunk (taskspace/compiled.py); after period k the loop
// calls update(chunk) when (k + 1) is a multiple of chunk, as the Python loop updates it.
#pragma once
#include <nanobind/nanobind.h>

namespace progress {

struct Bar {
  nanobind::object update;
  int chunk = 1;
  bool on = false;

  void load(const nanobind::dict& run_cfg) {
    if (!run_cfg.contains("progress") || run_cfg["progress"].is_none()) return;
    update = run_cfg["progress"];
    chunk = nanobind::cast<int>(run_cfg["chunk"]);
    on = chunk > 0;
  }

  void advanced(int k) {
    if (on && (k + 1) % chunk == 0) update(chunk);
  }
};

}  // namespace progress
