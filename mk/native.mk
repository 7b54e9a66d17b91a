# Native (host-compiled) tests of the firmware core and the C codec: GoogleTest via CMake/
# ctest. tests/native/CMakeLists.txt builds firmware/src/*.c as pipeless_core and adds one
# subfolder per area (protocol, core).
#
#   make test-native   configure, build and run every native suite
#   make protocol-gen  regenerate firmware/src/protocol_gen.[ch] from protocol/messages.yaml
.PHONY: test-native protocol-gen protocol-vectors

APT_PACKAGES += cmake libgtest-dev nlohmann-json3-dev gcc-avr avr-libc

NATIVE_BUILD := $(BUILD)/native

test: test-native

# The venv is needed: the staleness test and the since-test codec run protocol/gen_c.py.
test-native: venv
	cmake -S tests/native -B $(NATIVE_BUILD) -DCMAKE_BUILD_TYPE=Debug
	cmake --build $(NATIVE_BUILD) -j2
	cd $(NATIVE_BUILD) && ctest --output-on-failure -j2

protocol-gen: venv
	$(PY) protocol/gen_c.py

protocol-vectors: venv
	$(PY) protocol/vectors/gen_vectors.py
