// The ODrive S1 on the bench's spool, over its ASCII protocol (the Teensy's Serial1).
//
// The host commands a torque; before the first non-zero one reaches the motor the link arms the
// ODrive: torque control mode (control_mode 1), closed loop (requested_state 8), its own watchdog
// on (fed by the torque resent every TORQUE_RESEND_MS), and reads current_state back until it
// says closed loop. Armed, it reads active_errors every ODRIVE_POLL_MS. A reply that does not come
// within ODRIVE_REPLY_MS, or errors, end it: the torque is forgotten (the host commands it again,
// which re-arms, clearing the errors first) and the device says why (EVENT ODRIVE_SILENT,
// ODRIVE_ERROR; ODRIVE_ARMED once armed). No core state outside this class knows ASCII.
#pragma once

#include <cstddef>
#include <cstdint>

namespace tentacle {

constexpr uint32_t ODRIVE_REPLY_MS = 200;   // an ASCII read answers in a few ms at 115200 baud
constexpr uint32_t ODRIVE_POLL_MS = 500;    // active_errors while armed
constexpr uint8_t ODRIVE_ARM_READS = 10;    // current_state reads before arming is given up
constexpr int32_t ODRIVE_CLOSED_LOOP = 8;   // AxisState CLOSED_LOOP_CONTROL
constexpr uint8_t ODRIVE_LINE_MAX = 48;

// What the link sends and reads; the Teensy's HAL writes a line (newline added) to Serial1 and
// hands back each reply line without its newline.
class OdrivePort {
 public:
  virtual ~OdrivePort() = default;
  virtual void write_line(const char* line) = 0;
  virtual bool read_line(char* line, size_t size) = 0;  // false: no complete line waiting
};

enum class OdriveState : uint8_t { Off = 0, Arming = 1, Armed = 2, Silent = 3, Fault = 4 };

// What happened in one step, for the device to report.
struct OdriveNews {
  bool armed = false;
  bool silent = false;
  bool fault = false;
  int32_t arg = 0;  // silent: the query left unanswered (1 state, 2 errors); fault: the errors
};

class OdriveLink {
 public:
  explicit OdriveLink(OdrivePort& port) : port_(port) {}
  // One 1 ms step: `wanted` tells whether a non-zero torque is commanded and allowed.
  OdriveNews step(bool wanted, uint64_t now_us);
  OdriveState state() const { return state_; }
  bool armed() const { return state_ == OdriveState::Armed; }
  // A new torque command after a fault or silence: arm again (errors cleared first).
  void retry() {
    if (state_ == OdriveState::Silent || state_ == OdriveState::Fault) state_ = OdriveState::Off;
  }

 private:
  enum class Query : uint8_t { None = 0, State = 1, Errors = 2 };
  void ask(Query query, uint64_t now_us);
  bool parse(int32_t& value);

  OdrivePort& port_;
  OdriveState state_ = OdriveState::Off;
  Query awaiting_ = Query::None;
  uint64_t asked_us_ = 0;
  uint64_t polled_us_ = 0;
  uint8_t arm_reads_ = 0;
  bool had_fault_ = false;
};

}  // namespace tentacle
