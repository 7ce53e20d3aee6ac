// tentacle wire protocol v1 (firmware/PROTOCOL.md): COBS framing, CRC-16/CCITT-FALSE,
// little-endian message layouts. Portable C++17, no Arduino.h, no heap.
#pragma once

#include <cstddef>
#include <cstdint>

namespace tentacle {

constexpr uint8_t PROTOCOL_VERSION = 1;
constexpr size_t MAX_CHANNELS = 12;
constexpr size_t HALL_SENSORS = 6;
constexpr size_t HEADER_SIZE = 4;
constexpr size_t CRC_SIZE = 2;
constexpr size_t MAX_BODY = 250;
constexpr size_t MAX_PAYLOAD = MAX_BODY - HEADER_SIZE - CRC_SIZE;
constexpr size_t MAX_WIRE = MAX_BODY + MAX_BODY / 254 + 2;  // COBS overhead + delimiter

enum class Type : uint8_t {
  Hello = 0x01,
  Duty = 0x02,
  Torque = 0x03,
  Mode = 0x04,
  Gains = 0x05,
  Limits = 0x06,
  Heartbeat = 0x07,
  Forc = 0x08,
  DutyTimeout = 0x09,
  ClearFault = 0x0A,
  ThermalModel = 0x0B,
  Sense = 0x0C,
  HelloReply = 0x80,
  BenchSample = 0x81,
  TentacleSample = 0x82,
  Status = 0x83,
  Event = 0x84,
  ForcPoint = 0x85,
  Resistance = 0x86,
};

enum StateBit : uint16_t {
  STATE_WATCHDOG = 1u << 0,
  STATE_OVERHEAT = 1u << 1,
  STATE_FORC = 1u << 2,
  STATE_HOST = 1u << 3,
  STATE_LOOP = 1u << 4,
  STATE_THERMOCOUPLE = 1u << 5,
  STATE_BUDGET = 1u << 6,
};

enum class EventCode : uint8_t {
  Watchdog = 1,
  Overheat = 2,
  Clamped = 3,
  Rejected = 4,
  ForcDone = 5,
  ForcAborted = 6,
  Version = 7,
  DutyTimeout = 8,
  Thermocouple = 9,
  Budget = 10,
  ThermocoupleStuck = 11,
  FaultCleared = 12,
  OdriveArmed = 13,
  OdriveError = 14,
  OdriveSilent = 15,
};

enum class ChannelMode : uint8_t { Duty = 0, Current = 1, Temperature = 2 };
enum class Profile : uint8_t { Bench = 1, Tentacle = 2 };

// --- checksums and byte stuffing -------------------------------------------------
uint16_t crc16(const uint8_t* data, size_t size);
// Encodes `size` bytes into `out` (room for size + size/254 + 1); returns the length.
size_t cobs_encode(const uint8_t* data, size_t size, uint8_t* out);
// Decodes a COBS block (no delimiter); returns the length, or 0 if it is not valid COBS.
size_t cobs_decode(const uint8_t* data, size_t size, uint8_t* out);

// --- little-endian cursor ----------------------------------------------------------
class Writer {
 public:
  Writer(uint8_t* buffer, size_t capacity) : buf_(buffer), cap_(capacity) {}
  void u8(uint8_t v);
  void u16(uint16_t v);
  void i16(int16_t v) { u16(static_cast<uint16_t>(v)); }
  void u32(uint32_t v);
  void i32(int32_t v) { u32(static_cast<uint32_t>(v)); }
  void u64(uint64_t v);
  void f32(float v);
  size_t size() const { return len_; }
  bool ok() const { return ok_; }

 private:
  uint8_t* buf_;
  size_t cap_;
  size_t len_ = 0;
  bool ok_ = true;
};

class Reader {
 public:
  Reader(const uint8_t* data, size_t size) : data_(data), size_(size) {}
  uint8_t u8();
  uint16_t u16();
  int16_t i16() { return static_cast<int16_t>(u16()); }
  uint32_t u32();
  int32_t i32() { return static_cast<int32_t>(u32()); }
  uint64_t u64();
  float f32();
  size_t remaining() const { return size_ - pos_; }
  // True when every read stayed in bounds and the payload was consumed exactly.
  bool done() const { return ok_ && pos_ == size_; }

 private:
  bool take(size_t n);
  const uint8_t* data_;
  size_t size_;
  size_t pos_ = 0;
  bool ok_ = true;
};

// --- messages (field names as in PROTOCOL.md) --------------------------------------
struct ChannelValue {
  uint8_t channel;
  uint16_t value;
};

struct Hello {
  static constexpr Type TYPE = Type::Hello;
  uint8_t protocol;
};
struct Duty {
  static constexpr Type TYPE = Type::Duty;
  uint8_t count;
  ChannelValue items[MAX_CHANNELS];
};
struct Torque {
  static constexpr Type TYPE = Type::Torque;
  int32_t torque_unm;
};
struct Mode {
  static constexpr Type TYPE = Type::Mode;
  uint8_t channel;
  uint8_t mode;
  int32_t setpoint;
};
struct Gains {
  static constexpr Type TYPE = Type::Gains;
  uint8_t loop;
  float kp, ki, kd;
};
struct Limits {
  static constexpr Type TYPE = Type::Limits;
  int16_t overheat_cc;
  uint8_t count;
  ChannelValue items[MAX_CHANNELS];
};
struct Heartbeat {
  static constexpr Type TYPE = Type::Heartbeat;
};
struct Forc {
  static constexpr Type TYPE = Type::Forc;
  int16_t beta0_cc, alpha0_cc, step_cc;
  uint32_t hold_ms;
};
struct DutyTimeoutConfig {
  static constexpr Type TYPE = Type::DutyTimeout;
  uint16_t timeout_ms;
};
struct ClearFault {
  static constexpr Type TYPE = Type::ClearFault;
};
struct ThermalModelConfig {
  static constexpr Type TYPE = Type::ThermalModel;
  uint32_t heat_capacity_uj_per_k;  // sensible; 0: no model, the overheat cut on the thermocouple alone
  uint32_t latent_capacity_uj_per_k;  // added inside the transformation range
  int16_t transformation_low_cc, transformation_high_cc;
  uint32_t conductance_uw_per_k;
  int16_t ambient_cc;
};
struct SenseConfig {
  static constexpr Type TYPE = Type::Sense;
  uint8_t enable;            // 0: off (the boot state), 1: measure the wire's resistance
  uint16_t pulse_period_ms;  // 0: no sensing pulses; else one 1 ms pulse per period at duty 0
};
struct HelloReply {
  static constexpr Type TYPE = Type::HelloReply;
  uint8_t protocol, fw_major, fw_minor, fw_patch, profile, channels;
  uint16_t sample_hz, watchdog_ms, pwm_hz;
};
struct BenchSample {
  static constexpr Type TYPE = Type::BenchSample;
  uint64_t t_us;
  int32_t encoder;
  int16_t temperature_cc;
  int16_t current_ma;
  uint16_t battery_mv;
  uint16_t duty;
  uint8_t mode;
  uint8_t state;
};
struct TentacleSample {
  static constexpr Type TYPE = Type::TentacleSample;
  uint64_t t_us;
  uint16_t hall[HALL_SENSORS];
  uint16_t duty[MAX_CHANNELS];
  uint8_t state;
};
struct Status {
  static constexpr Type TYPE = Type::Status;
  uint64_t t_us;
  uint16_t state;
  uint32_t rx_ok, rx_crc, rx_malformed, rx_lost, rx_duplicate, rx_stale;
  uint16_t watchdog_trips;
};
struct Event {
  static constexpr Type TYPE = Type::Event;
  uint64_t t_us;
  uint8_t code;
  uint8_t channel;
  int32_t arg;
};
struct ForcPoint {
  static constexpr Type TYPE = Type::ForcPoint;
  uint64_t t_us;
  uint16_t index;
  int16_t alpha_cc, beta_cc, temperature_cc;
  int32_t encoder;
};
struct Resistance {
  static constexpr Type TYPE = Type::Resistance;
  uint64_t t_us;
  uint8_t channel;
  uint16_t samples;          // on-phase (current, battery) pairs behind it
  uint32_t resistance_uohm;  // battery voltage / current, both in the PWM's on-phase
  uint32_t std_uohm;         // standard error of that estimate
};

// put(): writes the payload; get(): reads it, false unless the length is exact and valid.
#define TENTACLE_MESSAGE(T)   \
  void put(Writer& w, const T& m); \
  bool get(Reader& r, T& m);
TENTACLE_MESSAGE(Hello)
TENTACLE_MESSAGE(Duty)
TENTACLE_MESSAGE(Torque)
TENTACLE_MESSAGE(Mode)
TENTACLE_MESSAGE(Gains)
TENTACLE_MESSAGE(Limits)
TENTACLE_MESSAGE(Heartbeat)
TENTACLE_MESSAGE(Forc)
TENTACLE_MESSAGE(DutyTimeoutConfig)
TENTACLE_MESSAGE(ClearFault)
TENTACLE_MESSAGE(ThermalModelConfig)
TENTACLE_MESSAGE(SenseConfig)
TENTACLE_MESSAGE(HelloReply)
TENTACLE_MESSAGE(BenchSample)
TENTACLE_MESSAGE(TentacleSample)
TENTACLE_MESSAGE(Status)
TENTACLE_MESSAGE(Event)
TENTACLE_MESSAGE(ForcPoint)
TENTACLE_MESSAGE(Resistance)
#undef TENTACLE_MESSAGE

// --- frames ------------------------------------------------------------------------
// Header + payload + CRC, COBS-encoded, 0x00-terminated, into `out` (MAX_WIRE bytes).
// Returns the wire length, or 0 if the payload is too long.
size_t encode_frame(Type type, uint16_t seq, const uint8_t* payload, size_t size, uint8_t* out);

template <typename Message>
size_t encode_message(const Message& message, uint16_t seq, uint8_t* out) {
  uint8_t payload[MAX_PAYLOAD];
  Writer w(payload, sizeof payload);
  put(w, message);
  return w.ok() ? encode_frame(Message::TYPE, seq, payload, w.size(), out) : 0;
}

struct Frame {
  uint8_t version;
  uint8_t type;
  uint16_t seq;
  uint8_t payload[MAX_PAYLOAD];
  size_t size;
};

struct RxCounters {
  uint32_t ok = 0, crc = 0, cobs = 0, short_frame = 0, overflow = 0, version = 0;
};

// WrongVersion: a CRC-valid frame of another protocol version (`frame` holds its version and
// type only), so a device can still answer a HELLO and say which versions meet.
enum class Decoded : uint8_t { Nothing, Frame, Error, WrongVersion };

// Byte-stream decoder: feed bytes, get a frame at each delimiter that passes COBS, length,
// CRC and version checks (the payload's type-specific layout is the consumer's to check).
class FrameDecoder {
 public:
  Decoded push(uint8_t byte, Frame& frame);
  const RxCounters& counters() const { return counters_; }

 private:
  uint8_t buf_[MAX_WIRE];
  size_t len_ = 0;
  bool overflowed_ = false;
  RxCounters counters_;
};

// True when `payload` is exactly the layout of message type `type`; `known` tells whether
// the type exists at all (so a receiver can count 'type' and 'length' separately).
bool payload_valid(uint8_t type, const uint8_t* payload, size_t size, bool& known);

// Sequence rule of PROTOCOL.md: d = seq - last (mod 2^16).
enum class SeqVerdict : uint8_t { InOrder, Gap, Duplicate, Stale };
class SeqTracker {
 public:
  SeqVerdict check(uint16_t seq);  // updates `last` when accepted
  void reset() { primed_ = false; }
  uint32_t lost = 0, duplicate = 0, stale = 0;

 private:
  bool primed_ = false;
  uint16_t last_ = 0;
};

}  // namespace tentacle
