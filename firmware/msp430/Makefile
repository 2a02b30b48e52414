SHELL := /bin/bash
.DEFAULT_GOAL := all
# FALCO-4 valve controller firmware (docs/firmware.md).
#   make          cross-build build/msp430/falco_fw.{elf,hex}, print flash/RAM use, fail over budget
#   make host     build/host/libfalco_fw.so (the core for the simulator, via ctypes)
#   make test     C unit tests (ASan + UBSan) on the shared vectors, then a bounded libFuzzer run
#   make flash    program a LaunchPad over its rf2500 interface with mspdebug
#   make clean
# Toolchain: Debian's clang, lld, llvm and msp430mcu (no msp430-gcc needed).

CC        ?= cc
CLANG     ?= clang
LD_LLD    ?= ld.lld
OBJCOPY   ?= llvm-objcopy
SIZE      ?= llvm-size
OBJDUMP   ?= llvm-objdump
MSP_INC   ?= /usr/msp430/include
MSP_LDDIR ?= /usr/msp430/lib/ldscripts/msp430g2553
ARM_KEY   ?= 0x464C4B34
FLASH_BUDGET ?= 4096
RAM_BUDGET   ?= 256
FUZZ_RUNS    ?= 200000
# (capped at 15 s of fuzzing so that `make test` stays fast on a slow machine)

VECTORS := ../../tests/vectors/link_frames.txt
CORE    := src/falco_fw.c src/falco_proto.c
HDRS    := $(wildcard include/*.h)
CHIP    := chip/startup.c chip/hal_msp430.c chip/libc_min.c

B  := build
BM := $(B)/msp430
BH := $(B)/host

WARN := -Wall -Wextra -Werror -Wshadow -Wconversion -Wno-sign-conversion
KEYDEF := -DFALCO_FW_ARM_KEY=$(ARM_KEY)ul

MCU_CFLAGS := --target=msp430 -mmcu=msp430g2553 -Os -std=c11 -ffreestanding -fno-builtin \
              -ffunction-sections -fdata-sections -I$(MSP_INC) -Iinclude $(WARN) $(KEYDEF)
HOST_CFLAGS := -O2 -g -std=c11 -fPIC -Iinclude $(WARN) $(KEYDEF)
SAN := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer

.PHONY: all host test fuzz flash clean size p1-atomic FORCE

# The key is compiled in: a build with another ARM_KEY must recompile although no source
# changed (else `make ARM_KEY=... flash` after a default build flashes the default key).
# The stamp is rewritten, and so newer than what depends on it, only when the key differs.
KEY_STAMP := $(B)/arm_key.stamp
$(KEY_STAMP): FORCE
	@mkdir -p $(B); echo '$(ARM_KEY)' | cmp -s - $@ || echo '$(ARM_KEY)' > $@

all: $(BM)/falco_fw.hex size p1-atomic

$(BM)/%.o: %.c $(HDRS) $(KEY_STAMP) | $(BM)/src $(BM)/chip
	$(CLANG) $(MCU_CFLAGS) -c $< -o $@

$(BM)/src $(BM)/chip $(BH):
	mkdir -p $@

$(BM)/falco_fw.elf: $(addprefix $(BM)/,$(CORE:.c=.o) $(CHIP:.c=.o)) chip/msp430g2553.ld
	$(LD_LLD) -T chip/msp430g2553.ld -L $(MSP_LDDIR) --gc-sections -Map=$(BM)/falco_fw.map \
	  -o $@ $(filter %.o,$^)

$(BM)/falco_fw.hex: $(BM)/falco_fw.elf
	$(OBJCOPY) -O ihex $< $@

# Flash = code + constants + .data's initial image + the 32-byte vector table.
# RAM = .data + .bss (static); the stack takes the rest of the 512 bytes.
size: $(BM)/falco_fw.elf
	@$(SIZE) -A $< | awk -v fb=$(FLASH_BUDGET) -v rb=$(RAM_BUDGET) ' \
	  $$1 == ".text" || $$1 == ".rodata" || $$1 == ".vectors" { flash += $$2 } \
	  $$1 == ".data" { flash += $$2; ram += $$2 } $$1 == ".bss" { ram += $$2 } \
	  END { printf "falco_fw.elf: flash %d / %d bytes, static RAM %d / %d bytes (stack: %d bytes left)\n", \
	        flash, fb, ram, rb, 512 - ram; \
	        if (flash > fb || ram > rb) { print "over budget"; exit 1 } }'

# P1OUT (address 0x21 = 33) is shared by the main loop and the soft-PWM interrupts: no
# instruction may copy it into a register (a read-modify-write an interrupt could split).
p1-atomic: $(BM)/falco_fw.elf
	@if $(OBJDUMP) -d $< | grep -E "&33, r[0-9]+|&33,r[0-9]+" ; then \
	  echo "P1OUT read into a register: use single bis.b/bic.b on P1OUT"; exit 1; fi

host: $(BH)/libfalco_fw.so

$(BH)/libfalco_fw.so: $(CORE) host/hal_host.c $(HDRS) $(KEY_STAMP) | $(BH)
	$(CC) $(HOST_CFLAGS) -shared -o $@ $(CORE) host/hal_host.c

$(BH)/test_core: tests/test_core.c $(CORE) host/hal_host.c $(HDRS) $(KEY_STAMP) | $(BH)
	$(CLANG) $(HOST_CFLAGS) $(SAN) -o $@ tests/test_core.c $(CORE) host/hal_host.c

# The chip's hardware layer on the host, against a fake register file and a timer model.
$(BH)/test_chip_hal: tests/test_chip_hal.c tests/chip_regs.c chip/hal_msp430.c $(CORE) host/hal_host.c $(HDRS) $(KEY_STAMP) | $(BH)
	$(CLANG) $(HOST_CFLAGS) -Wno-conversion -D__MSP430G2553__ -isystem $(MSP_INC) $(SAN) -o $@ \
	  tests/test_chip_hal.c tests/chip_regs.c $(CORE)

# The fuzzer arms with a 5 ms warning so that half its inputs start armed cheaply.
$(BH)/fuzz_parser: tests/fuzz_parser.c $(CORE) host/hal_host.c $(HDRS) $(KEY_STAMP) | $(BH)
	$(CLANG) $(HOST_CFLAGS) -DFALCO_FW_ARM_WARNING_MS=5u -fsanitize=fuzzer,address,undefined \
	  -fno-sanitize-recover=all -o $@ tests/fuzz_parser.c $(CORE) host/hal_host.c

test: $(BH)/test_core $(BH)/test_chip_hal $(BH)/fuzz_parser
	$(BH)/test_core $(VECTORS)
	$(BH)/test_chip_hal
	python3 tests/fuzz_seeds.py $(VECTORS) $(BH)/corpus
	$(BH)/fuzz_parser -runs=$(FUZZ_RUNS) -seed=1 -max_len=256 -use_value_profile=1 -max_total_time=15 -print_final_stats=1 \
	  $(BH)/corpus \
	  2>&1 | grep -E "Done|stat::number_of_executed_units|ERROR|SUMMARY|crash" ; \
	  test $${PIPESTATUS[0]} -eq 0

fuzz: $(BH)/fuzz_parser
	python3 tests/fuzz_seeds.py $(VECTORS) $(BH)/corpus
	$(BH)/fuzz_parser -max_total_time=600 -use_value_profile=1 $(BH)/corpus

flash: $(BM)/falco_fw.elf
	mspdebug rf2500 "prog $<" "verify $<"

clean:
	rm -rf $(B)
