// Playback timing of a trajectory: which point to command when. Each point is commanded once
// when its dwell starts; the board then holds it for the dwell. Pause freezes the remaining
// dwell, Play resumes it. After the last dwell of the last loop the state is kDone.
#pragma once

#include <cstdint>

namespace rig {

enum class PlaybackState : uint8_t { kIdle = 0, kPlaying = 1, kPaused = 2, kDone = 3 };

struct PlaySettings {
  uint32_t dwell_ms = 5000;
  uint32_t loops = 1;
  bool standalone = false;  // link loss does not stop this playback
};

enum class PlaybackEvent : uint8_t { kNone, kCommandPoint, kFinished };

class Player {
 public:
  // Starts at point 0 of loop 0 (the caller commands it: returns kCommandPoint), or resumes
  // a paused playback (kNone: the held point stays).
  PlaybackEvent play(uint32_t now_ms, uint32_t point_count, const PlaySettings& settings);
  void pause(uint32_t now_ms);
  void stop() { state_ = PlaybackState::kIdle; }
  void reset() { state_ = PlaybackState::kIdle; index_ = 0; loop_ = 0; }

  // Advances time: kCommandPoint when the next point's dwell starts, kFinished once at the end.
  PlaybackEvent step(uint32_t now_ms);

  PlaybackState state() const { return state_; }
  bool active() const { return state_ == PlaybackState::kPlaying || state_ == PlaybackState::kPaused; }
  bool standalone() const { return settings_.standalone; }
  uint32_t index() const { return index_; }
  uint32_t loop() const { return loop_; }
  uint32_t point_count() const { return point_count_; }

 private:
  PlaybackState state_ = PlaybackState::kIdle;
  PlaySettings settings_;
  uint32_t point_count_ = 0;
  uint32_t index_ = 0;
  uint32_t loop_ = 0;
  uint32_t dwell_start_ms_ = 0;
  uint32_t elapsed_at_pause_ms_ = 0;
};

}  // namespace rig
