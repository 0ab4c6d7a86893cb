# The instruction-counting TCG plugin, built with the host compiler as a shared library.
#   make -C tools/qemu O=<dir>     ->  <dir>/insn_count.so  (tools/ibb/bench_perf.py does this)
O ?= .
CC ?= cc
CFLAGS ?= -O2
PLUGIN_CFLAGS = -std=gnu11 -Wall -Wextra -Werror -fPIC -fvisibility=hidden

$(O)/insn_count.so: insn_count.c qemu_plugin_v1.h
	@mkdir -p $(O)
	$(CC) $(CFLAGS) $(PLUGIN_CFLAGS) -shared -o $@ insn_count.c

.PHONY: clean
clean:
	rm -f $(O)/insn_count.so
