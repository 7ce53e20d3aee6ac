// An ODrive S1's ASCII side, for the host: the firmware core's tests and the virtual device.
// Not part of the Teensy build (it allocates). It goes to closed loop once asked for it, answers
// reads of current_state and active_errors, clears its errors on "sc", and says nothing at all
// while not present (unpowered, or TX/RX swapped).
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <deque>
#include <string>
#include <vector>

namespace tentacle {

class OdriveEmulator {
 public:
  bool present = true;
  int32_t state = 1;  // IDLE
  int32_t errors = 0;
  bool keep_sent = false;  // a test's log of every line; a long-running device keeps none
  std::vector<std::string> sent;

  void write_line(const char* line) {
    const std::string command(line);
    if (keep_sent) sent.push_back(command);
    if (!present) return;
    if (command == "w axis0.requested_state 8") state = 8;
    if (command == "sc") errors = 0;
    if (command == "r axis0.current_state") replies_.push_back(std::to_string(state));
    if (command == "r axis0.active_errors") replies_.push_back(std::to_string(errors));
  }

  bool read_line(char* line, size_t size) {
    if (replies_.empty()) return false;
    std::strncpy(line, replies_.front().c_str(), size - 1);
    line[size - 1] = '\0';
    replies_.pop_front();
    return true;
  }

 private:
  std::deque<std::string> replies_;
};

}  // namespace tentacle
