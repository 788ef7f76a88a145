# The C MCU library (mm_frame.c, mm_mcu.c) and its host tools. Driven by the tests
# (tests/csim/), or by hand: `make -C firmware_bridge/c` builds the stand-in firmware.
#
#   make standin        host stand-in firmware (pty or stdio), -O2
#   make asan           the same with -fsanitize=address,undefined (the tests use this one)
#   make vectors        checks protocol/vectors/vectors.jsonl against the C library
#   make fuzz           libFuzzer target (clang), `make fuzz-run FUZZ_SECONDS=10` runs it,
#                       `make fuzz-cov` reports the library's line coverage by the corpus
#   make arm            Cortex-M4 build (arm-none-eabi-gcc -Os): size and stack usage
#   make CONFIG='-DMM_CFG_PROGRAM_CAPACITY=16' BUILD=build/small standin   another configuration

CC ?= gcc
CLANG ?= clang
ARM_CC ?= arm-none-eabi-gcc
ARM_SIZE ?= arm-none-eabi-size
BUILD ?= build
CONFIG ?=
PROTOCOL := ../../protocol/c
STRICT := -std=c99 -Wall -Wextra -Werror -pedantic -Wshadow -Wconversion -Wno-sign-conversion
CFLAGS_HOST := $(STRICT) -D_XOPEN_SOURCE=700 -I$(PROTOCOL) -I. $(CONFIG)
LIB := mm_frame.c mm_mcu.c
HEADERS := mm_frame.h mm_mcu.h $(PROTOCOL)/micromouse_protocol.h
SAN := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g -O1
FUZZ_SECONDS ?= 5
ARM_FLAGS := -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -Os -ffunction-sections \
             -fdata-sections -fstack-usage -fcallgraph-info=su $(STRICT) -I$(PROTOCOL) -I. $(CONFIG)

.PHONY: all standin asan vectors fuzz fuzz-run fuzz-cov arm clean
all: standin asan vectors

standin: $(BUILD)/mm_standin
asan: $(BUILD)/mm_standin_asan
vectors: $(BUILD)/mm_vectors
	$(BUILD)/mm_vectors ../../protocol/vectors/vectors.jsonl

$(BUILD):
	mkdir -p $(BUILD)

$(BUILD)/mm_standin: standin.c $(LIB) $(HEADERS) | $(BUILD)
	$(CC) $(CFLAGS_HOST) -O2 -o $@ standin.c $(LIB) -lm

$(BUILD)/mm_standin_asan: standin.c $(LIB) $(HEADERS) | $(BUILD)
	$(CC) $(CFLAGS_HOST) $(SAN) -o $@ standin.c $(LIB) -lm

$(BUILD)/mm_vectors: vectors.c $(LIB) $(HEADERS) | $(BUILD)
	$(CC) $(CFLAGS_HOST) $(SAN) -o $@ vectors.c $(LIB)

fuzz: $(BUILD)/mm_fuzz
$(BUILD)/mm_fuzz: fuzz.c $(LIB) $(HEADERS) | $(BUILD)
	$(CLANG) -std=c99 -Wall -Wextra -Werror -pedantic -I$(PROTOCOL) -I. $(CONFIG) -g -O1 \
	    -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all -o $@ fuzz.c $(LIB)

fuzz-run: $(BUILD)/mm_fuzz
	mkdir -p $(BUILD)/fuzz-corpus
	$(BUILD)/mm_fuzz -max_total_time=$(FUZZ_SECONDS) -max_len=2048 -print_final_stats=1 \
	    -artifact_prefix=$(BUILD)/ \
	    $(BUILD)/fuzz-corpus fuzz_corpus

# line coverage of the library by the corpus (the kept seeds and what fuzz-run added)
fuzz-cov: | $(BUILD)
	mkdir -p $(BUILD)/fuzz-corpus
	$(CLANG) -std=c99 -I$(PROTOCOL) -I. $(CONFIG) -g -O0 -fprofile-instr-generate -fcoverage-mapping \
	    -fsanitize=fuzzer -o $(BUILD)/mm_fuzz_cov fuzz.c $(LIB)
	LLVM_PROFILE_FILE=$(BUILD)/fuzz.profraw $(BUILD)/mm_fuzz_cov -runs=0 $(BUILD)/fuzz-corpus fuzz_corpus
	llvm-profdata merge -o $(BUILD)/fuzz.profdata $(BUILD)/fuzz.profraw
	llvm-cov report $(BUILD)/mm_fuzz_cov -instr-profile=$(BUILD)/fuzz.profdata $(LIB)

arm: $(BUILD)/mm_standin | $(BUILD)
	mkdir -p $(BUILD)/arm
	cd $(BUILD)/arm && for f in $(LIB); do \
	    $(ARM_CC) $(ARM_FLAGS) -I$(CURDIR)/$(PROTOCOL) -I$(CURDIR) -c $(CURDIR)/$$f -o $${f%.c}.o || exit 1; done
	$(ARM_CC) $(ARM_FLAGS) -c footprint.c -o $(BUILD)/arm/footprint.o
	$(ARM_CC) $(ARM_FLAGS) --specs=nano.specs --specs=nosys.specs -Wl,--gc-sections \
	    -o $(BUILD)/arm/footprint.elf $(BUILD)/arm/footprint.o $(BUILD)/arm/mm_frame.o $(BUILD)/arm/mm_mcu.o
	@echo "library objects (Cortex-M4, -Os):"
	$(ARM_SIZE) -t $(BUILD)/arm/mm_frame.o $(BUILD)/arm/mm_mcu.o
	@echo "linked into a minimal board (newlib-nano; bss holds the mm_mcu object):"
	$(ARM_SIZE) $(BUILD)/arm/footprint.elf
	@echo "worst-case stack (static frames, from -fcallgraph-info=su):"
	python3 stack_depth.py $(BUILD)/arm mm_poll mm_rx_isr mm_init USART1_IRQHandler
	@echo "host stand-in (x86-64, -O2):"
	size $(BUILD)/mm_standin

clean:
	rm -rf $(BUILD)
