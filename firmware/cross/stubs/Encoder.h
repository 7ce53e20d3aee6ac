// Paul Stoffregen's Encoder library as ../../src/main.cpp calls it; see Arduino.h here.
#pragma once

#include <cstdint>

class Encoder {
 public:
  Encoder(uint8_t pin_a, uint8_t pin_b);
  int32_t read();
};
