# tests/vm — the statically linked test binary that runs inside the SocketCAN VM
# (tests/vm/socketcan_vm_test.sh). Native x86-64 builds only: the VM boots Debian's amd64 kernel,
# and sanitizer or fuzz builds cannot link statically.
ifeq ($(ARCH)$(CROSS)$(SAN)$(FUZZ),x86_64)
VM_TEST_BIN := $(BUILD)/vm/svla-vm-tests
tests: $(VM_TEST_BIN)

# Only the HAL and the kernels' basics; no tests/support (its malloc interposer cannot be linked
# into a static glibc binary) and GoogleTest without gtest_main (the file has its own main).
$(VM_TEST_BIN): $(OBJ)/tests/vm/socketcan_vm.o $(LIB)/libsvla_hal.a $(LIB)/libsvla_kernels.a
	@mkdir -p $(@D)
	@echo "  LD      $@ (static)"
	$(Q)$(CXX) -static $(LDFLAGS) $^ -lgtest -lyaml-cpp -o $@
endif
