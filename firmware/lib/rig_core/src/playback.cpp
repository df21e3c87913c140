#include "rig/playback.hpp"

namespace rig {

PlaybackEvent Player::play(uint32_t now_ms, uint32_t point_count, const PlaySettings& settings) {
  if (state_ == PlaybackState::kPlaying) return PlaybackEvent::kNone;
  if (state_ == PlaybackState::kPaused) {
    phase_start_ms_ = now_ms - elapsed_at_pause_ms_;
    state_ = PlaybackState::kPlaying;
    return PlaybackEvent::kNone;
  }
  settings_ = settings;
  if (settings_.loops == 0) settings_.loops = 1;
  point_count_ = point_count;
  index_ = 0;
  loop_ = 0;
  phase_start_ms_ = now_ms;
  state_ = PlaybackState::kPlaying;
  resting_ = settings_.rest_ms > 0;
  return resting_ ? PlaybackEvent::kRest : PlaybackEvent::kCommandPoint;
}

void Player::pause(uint32_t now_ms) {
  if (state_ != PlaybackState::kPlaying) return;
  elapsed_at_pause_ms_ = now_ms - phase_start_ms_;
  state_ = PlaybackState::kPaused;
}

PlaybackEvent Player::step(uint32_t now_ms) {
  if (state_ != PlaybackState::kPlaying) return PlaybackEvent::kNone;
  const uint32_t duration = resting_ ? settings_.rest_ms : settings_.dwell_ms;
  const uint32_t elapsed = now_ms - phase_start_ms_;
  if (elapsed < duration) return PlaybackEvent::kNone;
  // Advance from the scheduled end of the phase, not from now, so a late poll does not drift.
  // A poll more than a whole phase late (a stalled loop, a coarse accelerated clock) restarts
  // the schedule at now instead, so the unsigned difference stays below two phases and never
  // nears a wrap of the clock: exact for every dwell and rest up to kMaxDwellMs.
  if (elapsed - duration >= duration) {
    phase_start_ms_ = now_ms;
  } else {
    phase_start_ms_ += duration;
  }
  if (resting_) {
    resting_ = false;  // the rest is over: point 0 of this loop
    return PlaybackEvent::kCommandPoint;
  }
  if (++index_ >= point_count_) {
    index_ = 0;
    if (++loop_ >= settings_.loops) {
      loop_ = settings_.loops - 1;
      index_ = point_count_ - 1;
      state_ = PlaybackState::kDone;
      return PlaybackEvent::kFinished;
    }
    if (settings_.rest_ms > 0) {
      resting_ = true;
      return PlaybackEvent::kRest;
    }
  }
  return PlaybackEvent::kCommandPoint;
}

}  // namespace rig
