// Teensyduino's Wire (I2C master) as ../../src/main.cpp calls it; see Arduino.h here.
#pragma once

#include <cstdint>

class TwoWire {
 public:
  void begin();
  void setClock(uint32_t frequency);
  void beginTransmission(uint8_t address);
  std::size_t write(uint8_t data);
  uint8_t endTransmission(bool stop);
  uint8_t requestFrom(uint8_t address, uint8_t quantity);
  int read();
};

extern TwoWire Wire;
