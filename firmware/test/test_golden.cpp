// The golden frames (firmware/golden_frames.txt), shared with the Python tests: every
// frame decodes to the listed fields, re-encodes to the same bytes, and every 'reject'
// line is refused for the reason it gives.
#include <doctest/doctest.h>

#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "tentacle/protocol.hpp"

using namespace tentacle;

namespace {

struct Golden {
  std::string name, direction;
  std::vector<uint8_t> wire;
  std::map<std::string, std::string> fields;
};

std::vector<Golden> load_golden() {
  std::ifstream file(TENTACLE_GOLDEN_FRAMES);
  REQUIRE_MESSAGE(file.good(), "cannot open " TENTACLE_GOLDEN_FRAMES);
  std::vector<Golden> lines;
  std::string line;
  while (std::getline(file, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream in(line);
    Golden g;
    std::string hex, kv;
    in >> g.name >> g.direction >> hex;
    for (size_t i = 0; i + 1 < hex.size(); i += 2) {
      g.wire.push_back(static_cast<uint8_t>(std::stoul(hex.substr(i, 2), nullptr, 16)));
    }
    while (in >> kv) {
      const size_t eq = kv.find('=');
      g.fields[kv.substr(0, eq)] = kv.substr(eq + 1);
    }
    lines.push_back(g);
  }
  return lines;
}

using Fields = std::map<std::string, std::string>;
template <typename T>
std::string num(T v) { return std::to_string(v); }
template <size_t N>
std::string list(const uint16_t (&values)[N]) {
  std::string s;
  for (size_t i = 0; i < N; ++i) s += (i ? "," : "") + std::to_string(values[i]);
  return s;
}
std::string items(uint8_t count, const ChannelValue* values) {
  if (count == 0) return "-";
  std::string s;
  for (uint8_t i = 0; i < count; ++i) {
    s += (i ? ";" : "") + std::to_string(values[i].channel) + ":" + std::to_string(values[i].value);
  }
  return s;
}

Fields fields_of(const Hello& m) { return {{"protocol", num(m.protocol)}}; }
Fields fields_of(const Duty& m) { return {{"items", items(m.count, m.items)}}; }
Fields fields_of(const Torque& m) { return {{"torque_unm", num(m.torque_unm)}}; }
Fields fields_of(const Mode& m) {
  return {{"channel", num(m.channel)}, {"mode", num(m.mode)}, {"setpoint", num(m.setpoint)}};
}
Fields fields_of(const Gains& m) {
  return {{"loop", num(m.loop)}, {"kp", num(m.kp)}, {"ki", num(m.ki)}, {"kd", num(m.kd)}};
}
Fields fields_of(const Limits& m) { return {{"overheat_cc", num(m.overheat_cc)}, {"items", items(m.count, m.items)}}; }
Fields fields_of(const Heartbeat&) { return {}; }
Fields fields_of(const ClearFault&) { return {}; }
Fields fields_of(const ThermalModelConfig& m) {
  return {{"heat_capacity_uj_per_k", num(m.heat_capacity_uj_per_k)},
          {"latent_capacity_uj_per_k", num(m.latent_capacity_uj_per_k)},
          {"transformation_low_cc", num(m.transformation_low_cc)},
          {"transformation_high_cc", num(m.transformation_high_cc)},
          {"conductance_uw_per_k", num(m.conductance_uw_per_k)}, {"ambient_cc", num(m.ambient_cc)}};
}
Fields fields_of(const SenseConfig& m) {
  return {{"enable", num(m.enable)}, {"pulse_period_ms", num(m.pulse_period_ms)}};
}
Fields fields_of(const Resistance& m) {
  return {{"t_us", num(m.t_us)}, {"channel", num(m.channel)}, {"samples", num(m.samples)},
          {"resistance_uohm", num(m.resistance_uohm)}, {"std_uohm", num(m.std_uohm)}};
}
Fields fields_of(const Forc& m) {
  return {{"beta0_cc", num(m.beta0_cc)}, {"alpha0_cc", num(m.alpha0_cc)}, {"step_cc", num(m.step_cc)},
          {"hold_ms", num(m.hold_ms)}};
}
Fields fields_of(const DutyTimeoutConfig& m) { return {{"timeout_ms", num(m.timeout_ms)}}; }
Fields fields_of(const HelloReply& m) {
  return {{"protocol", num(m.protocol)}, {"fw_major", num(m.fw_major)}, {"fw_minor", num(m.fw_minor)},
          {"fw_patch", num(m.fw_patch)}, {"profile", num(m.profile)}, {"channels", num(m.channels)},
          {"sample_hz", num(m.sample_hz)}, {"watchdog_ms", num(m.watchdog_ms)}, {"pwm_hz", num(m.pwm_hz)}};
}
Fields fields_of(const BenchSample& m) {
  return {{"t_us", num(m.t_us)}, {"encoder", num(m.encoder)}, {"temperature_cc", num(m.temperature_cc)},
          {"current_ma", num(m.current_ma)}, {"battery_mv", num(m.battery_mv)}, {"duty", num(m.duty)},
          {"mode", num(m.mode)}, {"state", num(m.state)}};
}
Fields fields_of(const TentacleSample& m) {
  return {{"t_us", num(m.t_us)}, {"hall", list(m.hall)}, {"duty", list(m.duty)}, {"state", num(m.state)}};
}
Fields fields_of(const Status& m) {
  return {{"t_us", num(m.t_us)}, {"state", num(m.state)}, {"rx_ok", num(m.rx_ok)}, {"rx_crc", num(m.rx_crc)},
          {"rx_malformed", num(m.rx_malformed)}, {"rx_lost", num(m.rx_lost)}, {"rx_duplicate", num(m.rx_duplicate)},
          {"rx_stale", num(m.rx_stale)}, {"watchdog_trips", num(m.watchdog_trips)}};
}
Fields fields_of(const Event& m) {
  return {{"t_us", num(m.t_us)}, {"code", num(m.code)}, {"channel", num(m.channel)}, {"arg", num(m.arg)}};
}
Fields fields_of(const ForcPoint& m) {
  return {{"t_us", num(m.t_us)}, {"index", num(m.index)}, {"alpha_cc", num(m.alpha_cc)}, {"beta_cc", num(m.beta_cc)},
          {"temperature_cc", num(m.temperature_cc)}, {"encoder", num(m.encoder)}};
}

bool same_value(const std::string& expected, const std::string& actual) {
  char* end_e = nullptr;
  char* end_a = nullptr;
  const double e = std::strtod(expected.c_str(), &end_e);
  const double a = std::strtod(actual.c_str(), &end_a);
  if (*end_e == '\0' && *end_a == '\0') return e == a;  // numbers: compare values (0.5 vs 0.500000)
  return expected == actual;
}

// Decodes the frame as `Message`, compares its fields with the file's and re-encodes it.
template <typename Message>
void check_message(const Golden& g, const Frame& frame) {
  Message m{};
  Reader r(frame.payload, frame.size);
  REQUIRE_MESSAGE(get(r, m), g.name << ": payload does not match its layout");
  const Fields actual = fields_of(m);
  for (const auto& [key, value] : g.fields) {
    if (key == "seq") continue;
    REQUIRE_MESSAGE(actual.count(key), g.name << ": no field " << key);
    CHECK_MESSAGE(same_value(value, actual.at(key)), g.name << "." << key << ": file " << value << ", decoded "
                                                            << actual.at(key));
  }
  CHECK_MESSAGE(actual.size() == g.fields.size() - 1, g.name << ": the file lists a different set of fields");
  uint8_t wire[MAX_WIRE];
  const size_t n = encode_message(m, frame.seq, wire);
  CHECK_MESSAGE(std::vector<uint8_t>(wire, wire + n) == g.wire, g.name << ": re-encoding differs");
}

bool decode_by_type(const Golden& g, const Frame& frame) {
  switch (static_cast<Type>(frame.type)) {
    case Type::Hello: check_message<Hello>(g, frame); return true;
    case Type::Duty: check_message<Duty>(g, frame); return true;
    case Type::Torque: check_message<Torque>(g, frame); return true;
    case Type::Mode: check_message<Mode>(g, frame); return true;
    case Type::Gains: check_message<Gains>(g, frame); return true;
    case Type::Limits: check_message<Limits>(g, frame); return true;
    case Type::Heartbeat: check_message<Heartbeat>(g, frame); return true;
    case Type::Forc: check_message<Forc>(g, frame); return true;
    case Type::DutyTimeout: check_message<DutyTimeoutConfig>(g, frame); return true;
    case Type::ClearFault: check_message<ClearFault>(g, frame); return true;
    case Type::ThermalModel: check_message<ThermalModelConfig>(g, frame); return true;
    case Type::Sense: check_message<SenseConfig>(g, frame); return true;
    case Type::HelloReply: check_message<HelloReply>(g, frame); return true;
    case Type::BenchSample: check_message<BenchSample>(g, frame); return true;
    case Type::TentacleSample: check_message<TentacleSample>(g, frame); return true;
    case Type::Status: check_message<Status>(g, frame); return true;
    case Type::Event: check_message<Event>(g, frame); return true;
    case Type::ForcPoint: check_message<ForcPoint>(g, frame); return true;
    case Type::Resistance: check_message<Resistance>(g, frame); return true;
  }
  return false;
}

}  // namespace

TEST_CASE("every golden frame decodes to its fields and re-encodes to its bytes") {
  const std::vector<Golden> lines = load_golden();
  size_t checked = 0;
  for (const Golden& g : lines) {
    if (g.direction == "reject") continue;
    FrameDecoder decoder;
    Frame frame;
    Decoded last = Decoded::Nothing;
    for (uint8_t b : g.wire) last = decoder.push(b, frame);
    REQUIRE_MESSAGE(last == Decoded::Frame, g.name << ": not accepted");
    CHECK(frame.seq == std::stoul(g.fields.at("seq")));
    CHECK_MESSAGE(decode_by_type(g, frame), g.name << ": unknown type");
    ++checked;
  }
  CHECK(checked >= 14);
}

TEST_CASE("every golden reject is refused for its reason") {
  const std::vector<Golden> lines = load_golden();
  size_t checked = 0;
  for (const Golden& g : lines) {
    if (g.direction != "reject") continue;
    const std::string reason = g.fields.at("reason");
    FrameDecoder decoder;
    Frame frame;
    Decoded last = Decoded::Nothing;
    for (uint8_t b : g.wire) last = decoder.push(b, frame);
    const RxCounters& c = decoder.counters();
    INFO(g.name);
    if (reason == "crc") CHECK((last == Decoded::Error && c.crc == 1));
    else if (reason == "cobs") CHECK((last == Decoded::Error && c.cobs == 1));
    else if (reason == "short") CHECK((last == Decoded::Error && c.short_frame == 1));
    else if (reason == "version") CHECK((last == Decoded::WrongVersion && c.version == 1));
    else if (reason == "length" || reason == "type") {
      REQUIRE(last == Decoded::Frame);
      bool known = false;
      CHECK_FALSE(payload_valid(frame.type, frame.payload, frame.size, known));
      CHECK(known == (reason == "length"));
    } else FAIL("unknown reason " << reason);
    ++checked;
  }
  CHECK(checked >= 6);
}
