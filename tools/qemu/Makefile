# The instruction-counting TCG plugin, built with the host compiler as a shared library, and the
# host side of the libm comparison (its ARM side is ibb-qemu-libm.elf, preset qemu-m4).
#   make -C tools/qemu O=<dir>     ->  <dir>/insn_count.so <dir>/libm_cmp  (tools/ibb/bench_perf.py)
O ?= .
CC ?= cc
CFLAGS ?= -O2
PLUGIN_CFLAGS = -std=gnu11 -Wall -Wextra -Werror -fPIC -fvisibility=hidden

all: $(O)/insn_count.so $(O)/libm_cmp

$(O)/insn_count.so: insn_count.c qemu_plugin_v1.h
	@mkdir -p $(O)
	$(CC) $(CFLAGS) $(PLUGIN_CFLAGS) -shared -o $@ insn_count.c

$(O)/libm_cmp: libm_cmp.c ../../firmware/util/ibb_math.c ../../firmware/util/ibb_math.h
	@mkdir -p $(O)
	$(CC) -O2 -std=c11 -Wall -Wextra -Werror -ffp-contract=off -I../../firmware -o $@ libm_cmp.c ../../firmware/util/ibb_math.c -lm

.PHONY: all clean
clean:
	rm -f $(O)/insn_count.so $(O)/libm_cmp
