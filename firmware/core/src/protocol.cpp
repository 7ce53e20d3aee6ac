// Implementation of the wire protocol (firmware/PROTOCOL.md).
#include "tentacle/protocol.hpp"

#include <cstring>

namespace tentacle {

uint16_t crc16(const uint8_t* data, size_t size) {
  uint16_t crc = 0xFFFF;
  for (size_t i = 0; i < size; ++i) {
    crc = static_cast<uint16_t>(crc ^ (data[i] << 8));
    for (int bit = 0; bit < 8; ++bit) {
      crc = (crc & 0x8000) ? static_cast<uint16_t>((crc << 1) ^ 0x1021) : static_cast<uint16_t>(crc << 1);
    }
  }
  return crc;
}

size_t cobs_encode(const uint8_t* data, size_t size, uint8_t* out) {
  size_t code_at = 0, len = 1;
  uint8_t code = 1;
  for (size_t i = 0; i < size; ++i) {
    if (data[i] == 0) {
      out[code_at] = code;
      code_at = len++;
      code = 1;
      continue;
    }
    out[len++] = data[i];
    if (++code == 0xFF) {
      out[code_at] = code;
      code_at = len++;
      code = 1;
    }
  }
  out[code_at] = code;
  return len;
}

size_t cobs_decode(const uint8_t* data, size_t size, uint8_t* out) {
  size_t in = 0, len = 0;
  while (in < size) {
    const uint8_t code = data[in++];
    if (code == 0 || in + code - 1 > size) return 0;
    for (uint8_t i = 1; i < code; ++i) {
      if (data[in] == 0) return 0;
      out[len++] = data[in++];
    }
    if (code != 0xFF && in < size) out[len++] = 0;
  }
  return len;
}

// --- cursors ---------------------------------------------------------------------
void Writer::u8(uint8_t v) {
  if (len_ + 1 > cap_) { ok_ = false; return; }
  buf_[len_++] = v;
}
void Writer::u16(uint16_t v) { u8(static_cast<uint8_t>(v & 0xFF)); u8(static_cast<uint8_t>(v >> 8)); }
void Writer::u32(uint32_t v) { u16(static_cast<uint16_t>(v & 0xFFFF)); u16(static_cast<uint16_t>(v >> 16)); }
void Writer::u64(uint64_t v) { u32(static_cast<uint32_t>(v)); u32(static_cast<uint32_t>(v >> 32)); }
void Writer::f32(float v) {
  uint32_t bits;
  std::memcpy(&bits, &v, sizeof bits);
  u32(bits);
}

bool Reader::take(size_t n) {
  if (!ok_ || pos_ + n > size_) { ok_ = false; return false; }
  return true;
}
uint8_t Reader::u8() { return take(1) ? data_[pos_++] : 0; }
uint16_t Reader::u16() {
  if (!take(2)) return 0;
  const uint16_t v = static_cast<uint16_t>(data_[pos_] | (data_[pos_ + 1] << 8));
  pos_ += 2;
  return v;
}
uint32_t Reader::u32() {
  const uint32_t lo = u16();
  const uint32_t hi = u16();
  return lo | (hi << 16);
}
uint64_t Reader::u64() {
  const uint64_t lo = u32();
  const uint64_t hi = u32();
  return lo | (hi << 32);
}
float Reader::f32() {
  const uint32_t bits = u32();
  float v;
  std::memcpy(&v, &bits, sizeof v);
  return v;
}

// --- messages ----------------------------------------------------------------------
namespace {
void put_items(Writer& w, uint8_t count, const ChannelValue* items) {
  w.u8(count);
  for (uint8_t i = 0; i < count && i < MAX_CHANNELS; ++i) {
    w.u8(items[i].channel);
    w.u16(items[i].value);
  }
}
bool get_items(Reader& r, uint8_t& count, ChannelValue* items) {
  count = r.u8();
  if (count > MAX_CHANNELS || r.remaining() != 3u * count) return false;
  for (uint8_t i = 0; i < count; ++i) {
    items[i].channel = r.u8();
    items[i].value = r.u16();
  }
  return r.done();
}
}  // namespace

void put(Writer& w, const Hello& m) { w.u8(m.protocol); }
bool get(Reader& r, Hello& m) { m.protocol = r.u8(); return r.done(); }

void put(Writer& w, const Duty& m) { put_items(w, m.count, m.items); }
bool get(Reader& r, Duty& m) { return get_items(r, m.count, m.items); }

void put(Writer& w, const Torque& m) { w.i32(m.torque_unm); }
bool get(Reader& r, Torque& m) { m.torque_unm = r.i32(); return r.done(); }

void put(Writer& w, const Mode& m) { w.u8(m.channel); w.u8(m.mode); w.i32(m.setpoint); }
bool get(Reader& r, Mode& m) {
  m.channel = r.u8(); m.mode = r.u8(); m.setpoint = r.i32();
  return r.done();
}

void put(Writer& w, const Gains& m) { w.u8(m.loop); w.f32(m.kp); w.f32(m.ki); w.f32(m.kd); }
bool get(Reader& r, Gains& m) {
  m.loop = r.u8(); m.kp = r.f32(); m.ki = r.f32(); m.kd = r.f32();
  return r.done();
}

void put(Writer& w, const Limits& m) { w.i16(m.overheat_cc); put_items(w, m.count, m.items); }
bool get(Reader& r, Limits& m) { m.overheat_cc = r.i16(); return get_items(r, m.count, m.items); }

void put(Writer&, const Heartbeat&) {}
bool get(Reader& r, Heartbeat&) { return r.done(); }

void put(Writer& w, const Forc& m) { w.i16(m.beta0_cc); w.i16(m.alpha0_cc); w.i16(m.step_cc); w.u32(m.hold_ms); }
bool get(Reader& r, Forc& m) {
  m.beta0_cc = r.i16(); m.alpha0_cc = r.i16(); m.step_cc = r.i16(); m.hold_ms = r.u32();
  return r.done();
}
void put(Writer& w, const DutyTimeoutConfig& m) { w.u16(m.timeout_ms); }
bool get(Reader& r, DutyTimeoutConfig& m) {
  m.timeout_ms = r.u16();
  return r.done();
}

void put(Writer&, const ClearFault&) {}
bool get(Reader& r, ClearFault&) { return r.done(); }
void put(Writer& w, const ThermalModelConfig& m) {
  w.u32(m.heat_capacity_uj_per_k); w.u32(m.latent_capacity_uj_per_k); w.i16(m.transformation_low_cc);
  w.i16(m.transformation_high_cc); w.u32(m.conductance_uw_per_k); w.i16(m.ambient_cc);
}
bool get(Reader& r, ThermalModelConfig& m) {
  m.heat_capacity_uj_per_k = r.u32(); m.latent_capacity_uj_per_k = r.u32(); m.transformation_low_cc = r.i16();
  m.transformation_high_cc = r.i16(); m.conductance_uw_per_k = r.u32(); m.ambient_cc = r.i16();
  return r.done();
}

void put(Writer& w, const SenseConfig& m) { w.u8(m.enable); w.u16(m.pulse_period_ms); }
bool get(Reader& r, SenseConfig& m) {
  m.enable = r.u8(); m.pulse_period_ms = r.u16();
  return r.done();
}

void put(Writer& w, const HelloReply& m) {
  w.u8(m.protocol); w.u8(m.fw_major); w.u8(m.fw_minor); w.u8(m.fw_patch); w.u8(m.profile); w.u8(m.channels);
  w.u16(m.sample_hz); w.u16(m.watchdog_ms); w.u16(m.pwm_hz);
}
bool get(Reader& r, HelloReply& m) {
  m.protocol = r.u8(); m.fw_major = r.u8(); m.fw_minor = r.u8(); m.fw_patch = r.u8(); m.profile = r.u8();
  m.channels = r.u8(); m.sample_hz = r.u16(); m.watchdog_ms = r.u16(); m.pwm_hz = r.u16();
  return r.done();
}

void put(Writer& w, const BenchSample& m) {
  w.u64(m.t_us); w.i32(m.encoder); w.i16(m.temperature_cc); w.i16(m.current_ma); w.u16(m.battery_mv);
  w.u16(m.duty); w.u8(m.mode); w.u8(m.state);
}
bool get(Reader& r, BenchSample& m) {
  m.t_us = r.u64(); m.encoder = r.i32(); m.temperature_cc = r.i16(); m.current_ma = r.i16();
  m.battery_mv = r.u16(); m.duty = r.u16(); m.mode = r.u8(); m.state = r.u8();
  return r.done();
}

void put(Writer& w, const TentacleSample& m) {
  w.u64(m.t_us);
  for (uint16_t v : m.hall) w.u16(v);
  for (uint16_t v : m.duty) w.u16(v);
  w.u8(m.state);
}
bool get(Reader& r, TentacleSample& m) {
  m.t_us = r.u64();
  for (uint16_t& v : m.hall) v = r.u16();
  for (uint16_t& v : m.duty) v = r.u16();
  m.state = r.u8();
  return r.done();
}

void put(Writer& w, const Status& m) {
  w.u64(m.t_us); w.u16(m.state); w.u32(m.rx_ok); w.u32(m.rx_crc); w.u32(m.rx_malformed); w.u32(m.rx_lost);
  w.u32(m.rx_duplicate); w.u32(m.rx_stale); w.u16(m.watchdog_trips);
}
bool get(Reader& r, Status& m) {
  m.t_us = r.u64(); m.state = r.u16(); m.rx_ok = r.u32(); m.rx_crc = r.u32(); m.rx_malformed = r.u32();
  m.rx_lost = r.u32(); m.rx_duplicate = r.u32(); m.rx_stale = r.u32(); m.watchdog_trips = r.u16();
  return r.done();
}

void put(Writer& w, const Event& m) { w.u64(m.t_us); w.u8(m.code); w.u8(m.channel); w.i32(m.arg); }
bool get(Reader& r, Event& m) {
  m.t_us = r.u64(); m.code = r.u8(); m.channel = r.u8(); m.arg = r.i32();
  return r.done();
}

void put(Writer& w, const ForcPoint& m) {
  w.u64(m.t_us); w.u16(m.index); w.i16(m.alpha_cc); w.i16(m.beta_cc); w.i16(m.temperature_cc); w.i32(m.encoder);
}
bool get(Reader& r, ForcPoint& m) {
  m.t_us = r.u64(); m.index = r.u16(); m.alpha_cc = r.i16(); m.beta_cc = r.i16(); m.temperature_cc = r.i16();
  m.encoder = r.i32();
  return r.done();
}

void put(Writer& w, const Resistance& m) {
  w.u64(m.t_us); w.u8(m.channel); w.u16(m.samples); w.u32(m.resistance_uohm); w.u32(m.std_uohm);
}
bool get(Reader& r, Resistance& m) {
  m.t_us = r.u64(); m.channel = r.u8(); m.samples = r.u16(); m.resistance_uohm = r.u32();
  m.std_uohm = r.u32();
  return r.done();
}

namespace {
template <typename Message>
bool layout_ok(const uint8_t* payload, size_t size) {
  Message m;
  Reader r(payload, size);
  return get(r, m);
}
}  // namespace

bool payload_valid(uint8_t type, const uint8_t* payload, size_t size, bool& known) {
  known = true;
  switch (static_cast<Type>(type)) {
    case Type::Hello: return layout_ok<Hello>(payload, size);
    case Type::Duty: return layout_ok<Duty>(payload, size);
    case Type::Torque: return layout_ok<Torque>(payload, size);
    case Type::Mode: return layout_ok<Mode>(payload, size);
    case Type::Gains: return layout_ok<Gains>(payload, size);
    case Type::Limits: return layout_ok<Limits>(payload, size);
    case Type::Heartbeat: return layout_ok<Heartbeat>(payload, size);
    case Type::Forc: return layout_ok<Forc>(payload, size);
    case Type::DutyTimeout: return layout_ok<DutyTimeoutConfig>(payload, size);
    case Type::ClearFault: return layout_ok<ClearFault>(payload, size);
    case Type::ThermalModel: return layout_ok<ThermalModelConfig>(payload, size);
    case Type::Sense: return layout_ok<SenseConfig>(payload, size);
    case Type::HelloReply: return layout_ok<HelloReply>(payload, size);
    case Type::BenchSample: return layout_ok<BenchSample>(payload, size);
    case Type::TentacleSample: return layout_ok<TentacleSample>(payload, size);
    case Type::Status: return layout_ok<Status>(payload, size);
    case Type::Event: return layout_ok<Event>(payload, size);
    case Type::ForcPoint: return layout_ok<ForcPoint>(payload, size);
    case Type::Resistance: return layout_ok<Resistance>(payload, size);
  }
  known = false;
  return false;
}

// --- frames ------------------------------------------------------------------------
size_t encode_frame(Type type, uint16_t seq, const uint8_t* payload, size_t size, uint8_t* out) {
  if (size > MAX_PAYLOAD) return 0;
  uint8_t body[MAX_BODY];
  body[0] = PROTOCOL_VERSION;
  body[1] = static_cast<uint8_t>(type);
  body[2] = static_cast<uint8_t>(seq & 0xFF);
  body[3] = static_cast<uint8_t>(seq >> 8);
  if (size) std::memcpy(body + HEADER_SIZE, payload, size);
  const size_t n = HEADER_SIZE + size;
  const uint16_t crc = crc16(body, n);
  body[n] = static_cast<uint8_t>(crc & 0xFF);
  body[n + 1] = static_cast<uint8_t>(crc >> 8);
  const size_t len = cobs_encode(body, n + CRC_SIZE, out);
  out[len] = 0;
  return len + 1;
}

Decoded FrameDecoder::push(uint8_t byte, Frame& frame) {
  if (byte != 0) {
    if (len_ < sizeof buf_) {
      buf_[len_++] = byte;
    } else if (!overflowed_) {
      overflowed_ = true;
      ++counters_.overflow;
    }
    return Decoded::Nothing;
  }
  const size_t len = len_;
  const bool overflowed = overflowed_;
  len_ = 0;
  overflowed_ = false;
  if (overflowed) return Decoded::Error;
  if (len == 0) return Decoded::Nothing;  // back-to-back delimiters: idle line
  uint8_t body[MAX_WIRE];
  const size_t n = cobs_decode(buf_, len, body);
  if (n == 0 || n > MAX_BODY) { ++counters_.cobs; return Decoded::Error; }
  if (n < HEADER_SIZE + CRC_SIZE) { ++counters_.short_frame; return Decoded::Error; }
  const uint16_t crc = static_cast<uint16_t>(body[n - 2] | (body[n - 1] << 8));
  if (crc16(body, n - CRC_SIZE) != crc) { ++counters_.crc; return Decoded::Error; }
  if (body[0] != PROTOCOL_VERSION) {
    ++counters_.version;
    frame.version = body[0];
    frame.type = body[1];
    frame.seq = 0;
    frame.size = 0;
    return Decoded::WrongVersion;
  }
  frame.version = body[0];
  frame.type = body[1];
  frame.seq = static_cast<uint16_t>(body[2] | (body[3] << 8));
  frame.size = n - HEADER_SIZE - CRC_SIZE;
  std::memcpy(frame.payload, body + HEADER_SIZE, frame.size);
  ++counters_.ok;
  return Decoded::Frame;
}

SeqVerdict SeqTracker::check(uint16_t seq) {
  if (!primed_) {
    primed_ = true;
    last_ = seq;
    return SeqVerdict::InOrder;
  }
  const uint16_t d = static_cast<uint16_t>(seq - last_);
  if (d == 0) { ++duplicate; return SeqVerdict::Duplicate; }
  if (d >= 0x8000) { ++stale; return SeqVerdict::Stale; }
  last_ = seq;
  if (d > 1) { lost += d - 1u; return SeqVerdict::Gap; }
  return SeqVerdict::InOrder;
}

}  // namespace tentacle
