// Playback timing of a trajectory: which point to command when. Each point is commanded once
// when its dwell starts; the board then holds it for the dwell. With a rest time, every loop
// begins with a vented rest of that long before its point 0, so every pass starts from the same
// state of a plant with memory. Pause freezes the remaining dwell (or rest), Play resumes it.
// After the last dwell of the last loop the state is kDone.
#pragma once

#include <cstdint>

namespace rig {

enum class PlaybackState : uint8_t { kIdle = 0, kPlaying = 1, kPaused = 2, kDone = 3 };

struct PlaySettings {
  uint32_t dwell_ms = 5000;
  uint32_t loops = 1;
  uint32_t rest_ms = 0;     // vented rest before point 0 of every loop (0: none)
  bool standalone = false;  // link loss does not stop this playback
};

// kRest: a loop's rest begins (the caller vents); kCommandPoint: a point's dwell begins.
enum class PlaybackEvent : uint8_t { kNone, kRest, kCommandPoint, kFinished };

class Player {
 public:
  // Starts at loop 0 (its rest, or point 0: the caller vents or commands it), or resumes a
  // paused playback (kNone: the held point, or the rest, goes on).
  PlaybackEvent play(uint32_t now_ms, uint32_t point_count, const PlaySettings& settings);
  void pause(uint32_t now_ms);
  void stop() { state_ = PlaybackState::kIdle; resting_ = false; }
  void reset() { stop(); index_ = 0; loop_ = 0; }

  // Advances time: kRest or kCommandPoint when the next phase begins, kFinished once at the end.
  PlaybackEvent step(uint32_t now_ms);

  PlaybackState state() const { return state_; }
  bool active() const { return state_ == PlaybackState::kPlaying || state_ == PlaybackState::kPaused; }
  bool standalone() const { return settings_.standalone; }
  // In a loop's rest (vented, before its point 0).
  bool resting() const { return active() && resting_; }
  uint32_t index() const { return index_; }
  uint32_t loop() const { return loop_; }
  uint32_t point_count() const { return point_count_; }

 private:
  PlaybackState state_ = PlaybackState::kIdle;
  PlaySettings settings_;
  uint32_t point_count_ = 0;
  uint32_t index_ = 0;
  uint32_t loop_ = 0;
  bool resting_ = false;
  uint32_t phase_start_ms_ = 0;  // when the current dwell (or rest) began, on schedule
  uint32_t elapsed_at_pause_ms_ = 0;
};

}  // namespace rig
