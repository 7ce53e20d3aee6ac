#include "tentacle/odrive.hpp"

#include <cstdlib>

namespace tentacle {

void OdriveLink::ask(Query query, uint64_t now_us) {
  port_.write_line(query == Query::State ? "r axis0.current_state" : "r axis0.active_errors");
  awaiting_ = query;
  asked_us_ = now_us;
}

bool OdriveLink::parse(int32_t& value) {
  char line[ODRIVE_LINE_MAX];
  if (!port_.read_line(line, sizeof line)) return false;
  char* end = nullptr;
  const long parsed = std::strtol(line, &end, 10);
  if (end == line) return false;  // not a number (an echo, noise): still waiting
  value = static_cast<int32_t>(parsed);
  return true;
}

OdriveNews OdriveLink::step(bool wanted, uint64_t now_us) {
  OdriveNews news;
  if (state_ == OdriveState::Off && wanted) {
    if (had_fault_) port_.write_line("sc");  // clear_errors
    port_.write_line("w axis0.controller.config.control_mode 1");
    port_.write_line("w axis0.config.watchdog_timeout 0.5");  // fed by the resent torque
    port_.write_line("w axis0.config.enable_watchdog 1");
    port_.write_line("w axis0.requested_state 8");
    state_ = OdriveState::Arming;
    arm_reads_ = 0;
    ask(Query::State, now_us);
    return news;
  }
  if (awaiting_ != Query::None) {
    int32_t value = 0;
    if (parse(value)) {
      const Query answered = awaiting_;
      awaiting_ = Query::None;
      if (answered == Query::State && state_ == OdriveState::Arming) {
        if (value == ODRIVE_CLOSED_LOOP) {
          state_ = OdriveState::Armed;
          polled_us_ = now_us;
          news.armed = true;
        } else if (++arm_reads_ >= ODRIVE_ARM_READS) {
          state_ = OdriveState::Fault;  // it answers but will not close the loop
          had_fault_ = true;
          news.fault = true;
          news.arg = value;
        } else {
          ask(Query::State, now_us);
        }
      } else if (answered == Query::Errors && value != 0) {
        state_ = OdriveState::Fault;
        had_fault_ = true;
        news.fault = true;
        news.arg = value;
      }
    } else if (now_us - asked_us_ >= ODRIVE_REPLY_MS * 1000ull) {
      news.silent = true;
      news.arg = static_cast<int32_t>(awaiting_);
      awaiting_ = Query::None;
      state_ = OdriveState::Silent;
    }
    return news;
  }
  if (state_ == OdriveState::Armed && now_us - polled_us_ >= ODRIVE_POLL_MS * 1000ull) {
    polled_us_ = now_us;
    ask(Query::Errors, now_us);
  }
  return news;
}

}  // namespace tentacle
