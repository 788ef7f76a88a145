# The C tree: the portable MCU library (lib/), the hosts and boards built on it (standin/,
# boards/) and the tools that check it (tools/). Driven by the tests (tests/csim/), or by hand:
# `make -C firmware_bridge/c` builds the stand-in firmware, its vectors check and its ASan build.
#
#   make standin        host stand-in firmware (pty or stdio), -O2
#   make asan           the same with -fsanitize=address,undefined (the tests use this one)
#   make vectors        checks protocol/vectors/vectors.jsonl against the C library
#   make fuzz           libFuzzer target (clang), `make fuzz-run FUZZ_SECONDS=10` runs it,
#                       `make fuzz-cov` reports the library's line coverage by the corpus
#   make arm            Cortex-M4 build (arm-none-eabi-gcc -Os): size and stack usage
#   make CONFIG='-DMM_CFG_PROGRAM_CAPACITY=16' BUILD=build/small standin   another configuration
#
# Every path is found from this file's own folder, not the current directory, so
# `make -C firmware_bridge/c`, `make -f firmware_bridge/c/Makefile` and a copy of the folder
# (`make -C COPY standin PROTOCOL=REPO/protocol/c`) all build the same:
#   PROTOCOL=DIR        the folder holding micromouse_protocol.h (default: the repository's
#                       protocol/c, two folders above this one)
#   VECTORS=FILE        the shared vectors `make vectors` checks (default: PROTOCOL/../vectors/vectors.jsonl)
#   BUILD=DIR           where the outputs go (default: build/ in this folder; a relative BUILD=
#                       is taken from the current directory, as make does)

HERE := $(patsubst %/,%,$(dir $(lastword $(MAKEFILE_LIST))))

CC ?= gcc
CLANG ?= clang
ARM_CC ?= arm-none-eabi-gcc
ARM_SIZE ?= arm-none-eabi-size
BUILD ?= $(HERE)/build
CONFIG ?=
PROTOCOL ?= $(HERE)/../../protocol/c
VECTORS ?= $(PROTOCOL)/../vectors/vectors.jsonl

LIB_DIR := $(HERE)/lib
LIB := $(LIB_DIR)/mm_frame.c $(LIB_DIR)/mm_mcu.c
HEADERS := $(LIB_DIR)/mm_frame.h $(LIB_DIR)/mm_mcu.h $(PROTOCOL)/micromouse_protocol.h
STANDIN := $(HERE)/standin/standin.c
VECTORS_C := $(HERE)/tools/vectors/vectors.c
FUZZ_C := $(HERE)/tools/fuzz/fuzz.c
FUZZ_CORPUS := $(HERE)/tools/fuzz/corpus
FOOTPRINT := $(HERE)/tools/footprint
INCLUDES := -I$(PROTOCOL) -I$(LIB_DIR)

STRICT := -std=c99 -Wall -Wextra -Werror -pedantic -Wshadow -Wconversion -Wno-sign-conversion
CFLAGS_HOST := $(STRICT) -D_XOPEN_SOURCE=700 $(INCLUDES) $(CONFIG)
SAN := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g -O1
FUZZ_SECONDS ?= 5
ARM_FLAGS := -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -Os -ffunction-sections \
             -fdata-sections -fstack-usage -fcallgraph-info=su $(STRICT) $(INCLUDES) $(CONFIG)

# every target but clean needs the protocol header: say so once, before any compiler runs
ifneq ($(filter-out clean,$(or $(MAKECMDGOALS),all)),)
ifeq ($(wildcard $(PROTOCOL)/micromouse_protocol.h),)
$(error no micromouse_protocol.h in PROTOCOL=$(PROTOCOL); set PROTOCOL= to the folder holding it (protocol/c in the repository))
endif
endif

.PHONY: all standin asan vectors fuzz fuzz-run fuzz-cov arm clean
all: standin asan vectors

standin: $(BUILD)/mm_standin
asan: $(BUILD)/mm_standin_asan
vectors: $(BUILD)/mm_vectors
	@test -f $(VECTORS) || { echo "no vectors file VECTORS=$(VECTORS); set VECTORS= to protocol/vectors/vectors.jsonl" >&2; exit 1; }
	$(BUILD)/mm_vectors $(VECTORS)

$(BUILD):
	mkdir -p $(BUILD)

$(BUILD)/mm_standin: $(STANDIN) $(LIB) $(HEADERS) | $(BUILD)
	$(CC) $(CFLAGS_HOST) -O2 -o $@ $(STANDIN) $(LIB) -lm

$(BUILD)/mm_standin_asan: $(STANDIN) $(LIB) $(HEADERS) | $(BUILD)
	$(CC) $(CFLAGS_HOST) $(SAN) -o $@ $(STANDIN) $(LIB) -lm

$(BUILD)/mm_vectors: $(VECTORS_C) $(LIB) $(HEADERS) | $(BUILD)
	$(CC) $(CFLAGS_HOST) $(SAN) -o $@ $(VECTORS_C) $(LIB)

fuzz: $(BUILD)/mm_fuzz
$(BUILD)/mm_fuzz: $(FUZZ_C) $(LIB) $(HEADERS) | $(BUILD)
	$(CLANG) -std=c99 -Wall -Wextra -Werror -pedantic $(INCLUDES) $(CONFIG) -g -O1 \
	    -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all -o $@ $(FUZZ_C) $(LIB)

fuzz-run: $(BUILD)/mm_fuzz
	mkdir -p $(BUILD)/fuzz-corpus
	$(BUILD)/mm_fuzz -max_total_time=$(FUZZ_SECONDS) -max_len=2048 -print_final_stats=1 \
	    -artifact_prefix=$(BUILD)/ \
	    $(BUILD)/fuzz-corpus $(FUZZ_CORPUS)

# line coverage of the library by the corpus (the kept seeds and what fuzz-run added)
fuzz-cov: | $(BUILD)
	mkdir -p $(BUILD)/fuzz-corpus
	$(CLANG) -std=c99 $(INCLUDES) $(CONFIG) -g -O0 -fprofile-instr-generate -fcoverage-mapping \
	    -fsanitize=fuzzer -o $(BUILD)/mm_fuzz_cov $(FUZZ_C) $(LIB)
	LLVM_PROFILE_FILE=$(BUILD)/fuzz.profraw $(BUILD)/mm_fuzz_cov -runs=0 $(BUILD)/fuzz-corpus $(FUZZ_CORPUS)
	llvm-profdata merge -o $(BUILD)/fuzz.profdata $(BUILD)/fuzz.profraw
	llvm-cov report $(BUILD)/mm_fuzz_cov -instr-profile=$(BUILD)/fuzz.profdata $(LIB)

# the library's objects, then the footprint board (tools/footprint) linked from them; GCC writes
# each object's .su and .ci beside it, which stack_depth.py reads
arm: $(BUILD)/mm_standin | $(BUILD)
	mkdir -p $(BUILD)/arm
	for f in $(LIB); do name=$${f##*/}; \
	    $(ARM_CC) $(ARM_FLAGS) -c $$f -o $(BUILD)/arm/$${name%.c}.o || exit 1; done
	$(ARM_CC) $(ARM_FLAGS) -c $(FOOTPRINT)/footprint.c -o $(BUILD)/arm/footprint.o
	$(ARM_CC) $(ARM_FLAGS) --specs=nano.specs --specs=nosys.specs -Wl,--gc-sections \
	    -o $(BUILD)/arm/footprint.elf $(BUILD)/arm/footprint.o $(BUILD)/arm/mm_frame.o $(BUILD)/arm/mm_mcu.o
	@echo "library objects (Cortex-M4, -Os):"
	$(ARM_SIZE) -t $(BUILD)/arm/mm_frame.o $(BUILD)/arm/mm_mcu.o
	@echo "linked into a minimal board (newlib-nano; bss holds the mm_mcu object):"
	$(ARM_SIZE) $(BUILD)/arm/footprint.elf
	@echo "worst-case stack (static frames, from -fcallgraph-info=su):"
	python3 $(FOOTPRINT)/stack_depth.py $(BUILD)/arm mm_poll mm_rx_isr mm_init USART1_IRQHandler
	@echo "host stand-in (x86-64, -O2):"
	size $(BUILD)/mm_standin

clean:
	rm -rf $(BUILD)
