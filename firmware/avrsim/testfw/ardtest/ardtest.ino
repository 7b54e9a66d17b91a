// Arduino-core test image for the simavr harness (not product firmware): checks what
// only an image built on the Arduino core has: HardwareSerial's 64-byte RX ring (the
// harness reads its head/tail to count drops), millis() off timer0, and loop() inlined
// into main() by LTO (the harness then times serialEventRun()).
//   Serial  (UART0): echo; 'D' = delay(50) inside loop()
//   Serial1 (UART1): 142 7 every 200 ms by millis()
unsigned long next_poll = 200;

void setup() {
  Serial.begin(57600);
  Serial1.begin(57600);
}

void loop() {
  while (Serial.available()) {
    int c = Serial.read();
    Serial.write(c);
    if (c == 'D') delay(50);
  }
  if ((long)(millis() - next_poll) >= 0) {
    next_poll += 200;
    Serial1.write(142);
    Serial1.write(7);
  }
}
