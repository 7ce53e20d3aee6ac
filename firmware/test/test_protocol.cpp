// COBS, CRC, cursors, the stream decoder and the sequence rule.
#include <doctest/doctest.h>

#include <algorithm>
#include <random>
#include <cstring>
#include <vector>

#include "tentacle/protocol.hpp"

using namespace tentacle;

namespace {
std::vector<uint8_t> cobs(const std::vector<uint8_t>& data) {
  std::vector<uint8_t> out(data.size() + data.size() / 254 + 2);
  out.resize(cobs_encode(data.data(), data.size(), out.data()));
  return out;
}
std::vector<Decoded> feed(FrameDecoder& decoder, const std::vector<uint8_t>& bytes, std::vector<Frame>* frames = nullptr) {
  std::vector<Decoded> results;
  Frame frame;
  for (uint8_t b : bytes) {
    const Decoded d = decoder.push(b, frame);
    if (d != Decoded::Nothing) results.push_back(d);
    if (d == Decoded::Frame && frames) frames->push_back(frame);
  }
  return results;
}
}  // namespace

TEST_CASE("CRC-16/CCITT-FALSE check value") {
  const char* check = "123456789";
  CHECK(crc16(reinterpret_cast<const uint8_t*>(check), 9) == 0x29B1);
  CHECK(crc16(nullptr, 0) == 0xFFFF);
}

TEST_CASE("COBS matches the published examples and round-trips") {
  CHECK(cobs({0x00}) == std::vector<uint8_t>{0x01, 0x01});
  CHECK(cobs({0x00, 0x00}) == std::vector<uint8_t>{0x01, 0x01, 0x01});
  CHECK(cobs({0x11, 0x22, 0x00, 0x33}) == std::vector<uint8_t>{0x03, 0x11, 0x22, 0x02, 0x33});
  CHECK(cobs({0x11, 0x22, 0x33, 0x44}) == std::vector<uint8_t>{0x05, 0x11, 0x22, 0x33, 0x44});
  std::vector<uint8_t> run(254);
  for (size_t i = 0; i < run.size(); ++i) run[i] = static_cast<uint8_t>(i + 1);
  const std::vector<uint8_t> encoded = cobs(run);
  REQUIRE(encoded.size() == 256);
  CHECK(encoded.front() == 0xFF);
  CHECK(encoded.back() == 0x01);
  for (size_t n : {0u, 1u, 100u, 253u, 254u, 255u, 300u}) {
    std::vector<uint8_t> data(n);
    for (size_t i = 0; i < n; ++i) data[i] = static_cast<uint8_t>((i * 37) % 7 == 0 ? 0 : i);
    const std::vector<uint8_t> e = cobs(data);
    CHECK(std::find(e.begin(), e.end(), 0) == e.end());
    std::vector<uint8_t> back(e.size());
    const size_t m = cobs_decode(e.data(), e.size(), back.data());
    back.resize(m);
    if (n) CHECK(back == data);
  }
}

TEST_CASE("COBS decode refuses a code that runs past the end") {
  const uint8_t bad[] = {0x05, 0xAA, 0xBB};
  uint8_t out[8];
  CHECK(cobs_decode(bad, sizeof bad, out) == 0);
}

TEST_CASE("Reader refuses short and long payloads") {
  const uint8_t four[] = {1, 2, 3, 4};
  Torque t{};
  Reader exact(four, 4);
  CHECK(get(exact, t));
  CHECK(t.torque_unm == 0x04030201);
  Reader shorter(four, 3);
  CHECK_FALSE(get(shorter, t));
  const uint8_t five[] = {1, 2, 3, 4, 5};
  Reader longer(five, 5);
  CHECK_FALSE(get(longer, t));
}

TEST_CASE("DUTY items must match their count") {
  const uint8_t claims_two_has_one[] = {2, 0, 0x00, 0x80};
  Duty d{};
  Reader r(claims_two_has_one, sizeof claims_two_has_one);
  CHECK_FALSE(get(r, d));
  const uint8_t thirteen[] = {13};
  Reader r2(thirteen, 1);
  CHECK_FALSE(get(r2, d));
}

TEST_CASE("the stream decoder resynchronises after garbage and counts why") {
  uint8_t wire[MAX_WIRE];
  const size_t n = encode_message(Heartbeat{}, 7, wire);
  std::vector<uint8_t> stream = {0x13, 0x37, 0xFE, 0x00};  // garbage run, then a delimiter
  stream.insert(stream.end(), wire, wire + n);
  std::vector<uint8_t> corrupted(wire, wire + n);
  corrupted[n - 2] ^= (corrupted[n - 2] == 0x80) ? 0x40 : 0x80;  // flips a CRC bit, no new 0x00
  stream.insert(stream.end(), corrupted.begin(), corrupted.end());
  stream.insert(stream.end(), wire, wire + n);
  FrameDecoder decoder;
  std::vector<Frame> frames;
  const std::vector<Decoded> results = feed(decoder, stream, &frames);
  CHECK(results == std::vector<Decoded>{Decoded::Error, Decoded::Frame, Decoded::Error, Decoded::Frame});
  REQUIRE(frames.size() == 2);
  CHECK(frames[0].seq == 7);
  CHECK(decoder.counters().ok == 2);
  CHECK(decoder.counters().crc + decoder.counters().cobs + decoder.counters().short_frame == 2);
  const std::vector<Decoded> after = feed(decoder, std::vector<uint8_t>(wire, wire + n));
  CHECK(after == std::vector<Decoded>{Decoded::Frame});
}

TEST_CASE("an over-long run is dropped as overflow and the next frame still decodes") {
  FrameDecoder decoder;
  std::vector<uint8_t> stream(600, 0x55);
  stream.push_back(0);
  uint8_t wire[MAX_WIRE];
  const size_t n = encode_message(Heartbeat{}, 1, wire);
  stream.insert(stream.end(), wire, wire + n);
  const std::vector<Decoded> results = feed(decoder, stream);
  CHECK(results == std::vector<Decoded>{Decoded::Error, Decoded::Frame});
  CHECK(decoder.counters().overflow == 1);
}

TEST_CASE("sequence rule: gaps counted, duplicates and stale dropped, wrap-around in order") {
  SeqTracker s;
  CHECK(s.check(65534) == SeqVerdict::InOrder);
  CHECK(s.check(65535) == SeqVerdict::InOrder);
  CHECK(s.check(0) == SeqVerdict::InOrder);
  CHECK(s.check(0) == SeqVerdict::Duplicate);
  CHECK(s.check(3) == SeqVerdict::Gap);
  CHECK(s.lost == 2);
  CHECK(s.check(2) == SeqVerdict::Stale);
  CHECK(s.check(4) == SeqVerdict::InOrder);
  CHECK(s.duplicate == 1);
  CHECK(s.stale == 1);
  s.reset();
  CHECK(s.check(100) == SeqVerdict::InOrder);
}

namespace {
// One random frame of a random type, seq = index (so an accepted frame names its original).
std::vector<uint8_t> random_frame(std::mt19937& rng, uint16_t seq) {
  uint8_t wire[MAX_WIRE];
  size_t n = 0;
  std::uniform_int_distribution<int> kind(0, 4);
  std::uniform_int_distribution<uint32_t> any;
  switch (kind(rng)) {
    case 0: n = encode_message(Heartbeat{}, seq, wire); break;
    case 1: {
      Duty d{};
      d.count = static_cast<uint8_t>(any(rng) % (MAX_CHANNELS + 1));
      for (uint8_t i = 0; i < d.count; ++i) d.items[i] = {i, static_cast<uint16_t>(any(rng))};
      n = encode_message(d, seq, wire);
      break;
    }
    case 2: n = encode_message(Torque{static_cast<int32_t>(any(rng))}, seq, wire); break;
    case 3: {
      BenchSample s{any(rng), static_cast<int32_t>(any(rng)), static_cast<int16_t>(any(rng)),
                    static_cast<int16_t>(any(rng)), static_cast<uint16_t>(any(rng)), 0, 0, 8};
      n = encode_message(s, seq, wire);
      break;
    }
    default: {
      TentacleSample s{};
      s.t_us = any(rng);
      for (uint16_t& h : s.hall) h = static_cast<uint16_t>(any(rng) & 0xFFFF);
      for (uint16_t& d : s.duty) d = static_cast<uint16_t>(any(rng) % 3 == 0 ? 0 : any(rng));
      n = encode_message(s, seq, wire);
    }
  }
  return std::vector<uint8_t>(wire, wire + n);
}
}  // namespace

TEST_CASE("1e5 frames at a bit-error rate of 1e-3 with garbage and truncation: no corrupt frame "
          "accepted, no intact one lost") {
  std::mt19937 rng(20261213);
  std::bernoulli_distribution flip(1e-3), garbage(0.01), truncate(0.01);
  std::uniform_int_distribution<int> bit(0, 7), garbage_len(1, 40), byte(0, 255);
  const size_t frames = 100000;
  std::vector<std::vector<uint8_t>> originals;
  std::vector<bool> intact(frames, false);
  std::vector<uint8_t> stream;
  bool previous_delimiter_ok = true;
  for (size_t i = 0; i < frames; ++i) {
    std::vector<uint8_t> wire = random_frame(rng, static_cast<uint16_t>(i));
    originals.push_back(wire);
    bool clean = previous_delimiter_ok;
    if (garbage(rng)) {
      for (int g = garbage_len(rng); g > 0; --g) stream.push_back(static_cast<uint8_t>(byte(rng)));
      clean = false;
    }
    std::vector<uint8_t> sent = wire;
    for (uint8_t& b : sent) {
      if (flip(rng)) { b ^= static_cast<uint8_t>(1u << bit(rng)); clean = false; }
    }
    if (truncate(rng)) {
      sent.resize(std::uniform_int_distribution<size_t>(0, sent.size() - 1)(rng));
      clean = false;
    }
    previous_delimiter_ok = !sent.empty() && sent.back() == 0 && sent.size() == wire.size();
    intact[i] = clean;
    stream.insert(stream.end(), sent.begin(), sent.end());
  }
  stream.push_back(0);
  FrameDecoder decoder;
  Frame frame;
  std::vector<bool> accepted(frames, false);
  size_t corrupt_accepted = 0, accepted_count = 0;
  // Frames 65536.. reuse seq numbers: identify an accepted frame by its position in the stream.
  size_t next_index = 0;
  for (uint8_t b : stream) {
    if (decoder.push(b, frame) != Decoded::Frame) continue;
    bool known = false;
    if (!payload_valid(frame.type, frame.payload, frame.size, known)) continue;
    ++accepted_count;
    // The original is the next one (mod 2^16) with this seq at or after next_index.
    size_t index = next_index;
    while (index < frames && static_cast<uint16_t>(index) != frame.seq) ++index;
    uint8_t wire[MAX_WIRE];
    const size_t n = index < frames ? encode_frame(static_cast<Type>(frame.type), frame.seq, frame.payload, frame.size, wire) : 0;
    if (index >= frames || std::vector<uint8_t>(wire, wire + n) != originals[index]) {
      ++corrupt_accepted;
      continue;
    }
    accepted[index] = true;
    next_index = index + 1;
  }
  size_t intact_count = 0, intact_lost = 0;
  for (size_t i = 0; i < frames; ++i) {
    intact_count += intact[i];
    intact_lost += intact[i] && !accepted[i];
  }
  MESSAGE("frames " << frames << ", intact " << intact_count << ", accepted " << accepted_count);
  CHECK(corrupt_accepted == 0);
  CHECK(intact_lost == 0);
  CHECK(intact_count > frames / 2);
}
