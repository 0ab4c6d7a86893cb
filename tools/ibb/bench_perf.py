"""./tools/bench perf: the firmware's budgets on the Cortex-M4F, measured (docs/performance.md).

What it does, every step a measurement of this tree:
  1. builds ibb-sim (host-release), ibb-qemu.elf (preset qemu-m4), ibb-firmware.elf (preset stm32f303)
     and the instruction-counting TCG plugin (tools/qemu, host compiler);
  2. replays the bench log (`harsh`, seed 1; `demo` with --quick) on QEMU mps2-an386 with
     -icount shift=0 and the plugin: instructions per epoch (mean, p99, max; plain IMU epochs,
     GNSS-update epochs, epochs that wrote flash), cost per module, peak stack by stack painting;
  3. replays the same log with ibb-sim on x86 and compares the tracks and events (ARM vs host);
  4. flash and static RAM of ibb-firmware.elf per section and per module from its map file, and
     the heap check (no malloc/free/_sbrk linked);
  5. host throughput of `harsh` (the replay suite) and callgrind's x86 instruction count per epoch
     inside ibb_app_epoch (independent of machine load).

The QEMU image carries the host register models (hal/host) under the drivers, where the STM32 has
its bus peripherals; their share of the instruction count is reported separately
(arm_insn_hal_model_per_epoch_mean) and is included in the arm_insn_* figures (conservative).
"""
from __future__ import annotations

import bisect
import csv
import json
import math
import os
import re
import shutil
import subprocess
import time
from pathlib import Path

if __package__ in (None, ""):  # run as a script: python tools/ibb/bench_perf.py PERF.json
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from ibb import bench  # noqa: E402
from ibb.bench import BENCH_DIR, ROOT, TOOLS, BenchError, log, run

QEMU = "qemu-system-arm"
QEMU_BUILD = ROOT / "build" / "qemu-m4"
QEMU_ELF = QEMU_BUILD / "ibb-qemu.elf"
QEMU_MAP = QEMU_BUILD / "ibb-qemu.map"
STM32_BUILD = ROOT / "build" / "stm32f303"
STM32_ELF = STM32_BUILD / "ibb-firmware.elf"
STM32_MAP = STM32_BUILD / "ibb-firmware.map"
PLUGIN_DIR = ROOT / "build" / "qemu-plugin"
PLUGIN = PLUGIN_DIR / "insn_count.so"
MARKERS = ("ibb_qemu_epoch_begin", "ibb_qemu_epoch_end_imu", "ibb_qemu_epoch_end_gnss", "ibb_qemu_epoch_end_flash",
           "ibb_qemu_epoch_end_erase")
KINDS = ("imu", "gnss", "flash", "erase")  # flash: programmed flash in the epoch; erase: erased a page
HEAP_SYMBOLS = ("malloc", "free", "calloc", "realloc", "_sbrk", "_sbrk_r", "_malloc_r", "_free_r", "_calloc_r",
                "_realloc_r")
# STM32F303VC regions (hal/stm32f303/stm32f303.ld)
FLASH_RANGE = (0x08000000, 0x08037800)  # program region; the key page and NV data follow
SRAM_RANGE = (0x20000000, 0x2000A000)
CCM_RANGE = (0x10000000, 0x10002000)
EARTH_R = 6378137.0


# ------------------------------------------------------------------------------------------------
# builds

def missing_tools() -> list[str]:
    return [t for t in (QEMU, "arm-none-eabi-gcc") if shutil.which(t) is None]


def build_preset(preset: str, target: str | None = None) -> None:
    """Configure once, then build incrementally (quick when up to date)."""
    if not (ROOT / "build" / preset / "build.ninja").exists():
        log(f"configuring {preset}")
        run(["cmake", "--preset", preset], cwd=ROOT)
    cmd = ["cmake", "--build", "--preset", preset, "-j", "2"]
    if target:
        cmd += ["--target", target]
    run(cmd, cwd=ROOT)


def ensure_qemu_image() -> Path:
    miss = missing_tools()
    if miss:
        raise BenchError(f"{', '.join(miss)} not installed (./tools/setup installs them)")
    build_preset("qemu-m4")
    return QEMU_ELF


def ensure_plugin() -> Path:
    run(["make", "-s", "-C", TOOLS / "qemu", f"O={PLUGIN_DIR}"], cwd=ROOT)
    return PLUGIN


def nm_symbols(elf: Path) -> dict:
    """name -> (address without the Thumb bit, size) of defined symbols."""
    r = run(["arm-none-eabi-nm", "-S", "--defined-only", elf])
    out = {}
    for line in r.stdout.splitlines():
        p = line.split()
        if len(p) == 4:
            out[p[3]] = (int(p[0], 16) & ~1, int(p[1], 16), p[2])
        elif len(p) == 3:
            out.setdefault(p[2], (int(p[0], 16) & ~1, 0, p[1]))
    return out


# ------------------------------------------------------------------------------------------------
# running the QEMU image

def _sh_arg(path: Path | str) -> str:
    s = str(path)
    if " " in s:
        raise BenchError(f"{s}: semihosting joins arguments with spaces: use a path without spaces")
    return s.replace(",", ",,")  # QEMU option syntax: a literal comma is doubled


def qemu_command(log_path: Path, out_dir: Path, elf: Path = QEMU_ELF, plugin_out: Path | None = None,
                 track_hz: float | None = None, extra=()) -> list:
    args = ["ibb-qemu", log_path, out_dir] + (["--track-hz", f"{track_hz:g}"] if track_hz else []) + list(extra)
    cmd = [QEMU, "-M", "mps2-an386", "-cpu", "cortex-m4", "-nographic", "-monitor", "none", "-serial", "none",
           "-icount", "shift=0",
           "-semihosting-config", "enable=on,target=native," + ",".join(f"arg={_sh_arg(a)}" for a in args),
           "-kernel", elf]
    if plugin_out is not None:
        syms = nm_symbols(elf)
        missing = [m for m in MARKERS if m not in syms]
        if missing:
            raise BenchError(f"{elf}: marker functions missing: {', '.join(missing)}")
        a = {m: f"{syms[m][0]:x}" for m in MARKERS}
        cmd += ["-plugin", f"{PLUGIN},begin={a[MARKERS[0]]},end_imu={a[MARKERS[1]]},end_gnss={a[MARKERS[2]]},"
                f"end_flash={a[MARKERS[3]]},end_erase={a[MARKERS[4]]},out={_sh_arg(plugin_out)}"]
    return cmd


def run_qemu(log_path: Path, out_dir: Path, elf: Path = QEMU_ELF, plugin_out: Path | None = None,
             timeout: float = 3600, extra=()) -> dict:
    """Replay log_path with ibb-qemu.elf; returns its summary.json plus wall_s and the console text."""
    out_dir.mkdir(parents=True, exist_ok=True)
    for f in ("track.csv", "events.json", "summary.json"):
        (out_dir / f).unlink(missing_ok=True)
    cmd = qemu_command(Path(log_path).resolve(), out_dir.resolve(), elf, plugin_out, extra=extra)
    t0 = time.monotonic()
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=timeout, cwd=ROOT)
    wall = time.monotonic() - t0
    if r.returncode != 0:
        tail = (r.stderr.strip() or r.stdout.strip()).splitlines()[-5:]
        raise BenchError(f"ibb-qemu on {log_path} exited {r.returncode}: " + " | ".join(tail))
    summary = json.loads((out_dir / "summary.json").read_text())
    summary["wall_s"] = wall
    summary["console"] = r.stdout + r.stderr
    return summary


def read_plugin_output(path: Path):
    """(kinds, counts, tbs, worst): per-epoch kind indices and instruction counts; per translated
    block (vaddr, insns, executions per kind [4], executions in the worst epoch of each kind [4]);
    kind -> index of its most expensive epoch."""
    kinds, counts, tbs = [], [], []
    worst = {}
    header = ""
    with open(path) as f:
        for line in f:
            if line.startswith("E "):
                _, k, c = line.split()
                kinds.append(int(k))
                counts.append(int(c))
            elif line.startswith("T "):
                p = line.split()
                tbs.append((int(p[1], 16), int(p[2]), [int(x) for x in p[3:7]], [int(x) for x in p[7:11]]))
            elif line.startswith("W "):
                _, k, i = line.split()
                worst[int(k)] = int(i)
            elif line.startswith("#"):
                header = line
    m = re.search(r"unbalanced (\d+) oom (\d+)", header)
    if not m or m.group(1) != "0" or m.group(2) != "0":
        raise BenchError(f"{path}: plugin output is not clean ({header.strip()!r})")
    return kinds, counts, tbs, worst


def percentile(values, q: float) -> float:
    """Linear interpolation between closest ranks (numpy's default)."""
    v = sorted(values)
    if not v:
        return float("nan")
    pos = (len(v) - 1) * q / 100.0
    lo = int(math.floor(pos))
    hi = min(lo + 1, len(v) - 1)
    return v[lo] + (v[hi] - v[lo]) * (pos - lo)


# ------------------------------------------------------------------------------------------------
# map files

_LIBS = ("libc", "libm", "libgcc", "libnosys", "libg")


def module_name(src: str) -> str:
    """A map file's input object -> a short module name: 'nav.c', 'board.c', 'libgcc', 'libc', ..."""
    m = re.search(r"([^/]+)\.a\(([^)]+)\)$", src)
    if m:
        lib, member = m.group(1), m.group(2)
        for t in _LIBS:
            if lib == t or lib.startswith(t + "_"):
                return t
        return re.sub(r"\.obj$|\.o$", "", member)
    return re.sub(r"\.obj$|\.o$", "", src.rsplit("/", 1)[-1])


def module_group(src: str) -> str:
    """Coarser: firmware / drivers / hal_host (models) / board / toolchain library."""
    if "libibb_firmware.a" in src:
        return "firmware"
    if "libibb_drivers.a" in src:
        return "drivers"
    if "libibb_hal_host.a" in src:
        return "hal_host_models"
    if "libibb_hal_common.a" in src:
        return "hal_common"
    for t in _LIBS:
        if f"/{t}.a(" in src or f"/{t}_" in src:
            return t
    return "board"


def group_of_path(path: str) -> str:
    """A source path (from DWARF) -> the group module_group() gives its object."""
    p = path.replace("\\", "/")
    if "/firmware/" in p:
        return "firmware"
    if "/drivers/" in p:
        return "drivers"
    if "/hal/host/" in p:
        return "hal_host_models"
    if p.endswith("/hal/err.c"):
        return "hal_common"
    return "board"


_LTO_SUFFIX = re.compile(r"(\.(lto_priv|part|constprop|isra|cold)\.\d+)+$")


def dwarf_symbol_files(elf: Path) -> dict:
    """name -> set of source files that define a function or file-scope variable of that name, from
    the DWARF of the image (the compile units of the original sources, which LTO keeps). A definition
    is a DIE with a name and no DW_AT_declaration, or one whose DW_AT_specification points at a
    declaration (a global also declared in a header). Empty without -g."""
    if not elf.exists():
        return {}
    r = subprocess.run(["arm-none-eabi-readelf", "--debug-dump=info", str(elf)], capture_output=True, text=True)
    out: dict = {}
    decl_names: dict = {}
    cu = None
    die = None  # [depth, tag, name, is_declaration, offset, specification offset]
    rx_die = re.compile(r"^\s*<(\d+)><([0-9a-f]+)>: Abbrev Number: \d+ \((DW_TAG_\w+)\)")
    rx_name = re.compile(r"^\s*<[0-9a-f]+>\s+DW_AT_name\s*:\s*(?:\([^)]*\):\s*)?(.+?)\s*$")
    rx_spec = re.compile(r"DW_AT_specification\s*:\s*<0x([0-9a-f]+)>")

    def close(d):
        nonlocal cu
        if d is None:
            return
        depth, tag, name, is_decl, off, spec = d
        if tag == "DW_TAG_compile_unit":
            cu = name if name and name.endswith(".c") else None  # "<artificial>": an LTO partition
            return
        if is_decl and name:
            decl_names[off] = name
            return
        if spec is not None and name is None:
            name = decl_names.get(spec)
        if depth == 1 and cu and name and tag in ("DW_TAG_subprogram", "DW_TAG_variable"):
            out.setdefault(name, set()).add(cu)

    for line in r.stdout.splitlines():
        m = rx_die.match(line)
        if m:
            close(die)
            die = [int(m.group(1)), m.group(3), None, False, int(m.group(2), 16), None]
            continue
        if die is None:
            continue
        if "DW_AT_name" in line and die[2] is None:
            m = rx_name.match(line)
            if m:
                die[2] = m.group(1)
        elif "DW_AT_declaration" in line:
            die[3] = True
        elif "DW_AT_specification" in line:
            m = rx_spec.search(line)
            if m:
                die[5] = int(m.group(1), 16)
    close(die)
    return out


class Attributor:
    """Address -> (module, group) of an image, from its map file; for code and data that link-time
    optimisation moved into ltrans partitions (the map then names /tmp/...ltrans0.ltrans.o), from
    the symbol at that address and the DWARF of its source file. A name declared in several files
    (static functions of the same name) is attributed to "a.c|b.c"; what has no symbol (merged string
    literals) to "?". Code inlined by LTO counts for the function it was inlined into."""

    def __init__(self, map_path: Path, elf: Path):
        self.secs = sorted((s for s in parse_map(map_path) if s["out"] is not None), key=lambda s: s["addr"])
        self.starts = [s["addr"] for s in self.secs]
        self.lto = any(".ltrans" in s["src"] for s in self.secs)
        self.files = dwarf_symbol_files(elf) if self.lto else {}
        syms = sorted((a, sz, n) for n, (a, sz, t) in (nm_symbols(elf).items() if elf.exists() else ())
                      if sz > 0 and t in "TtWwDdBbRr")
        self.sym_starts = [a for a, _, _ in syms]
        self.syms = syms
        self.text = [s for s in self.secs if s["out"] == ".text" and s["name"].startswith(".text")]
        self.text_starts = [s["addr"] for s in self.text]

    def symbol_at(self, addr: int) -> str | None:
        j = bisect.bisect_right(self.sym_starts, addr) - 1
        if j >= 0 and addr < self.syms[j][0] + max(1, self.syms[j][1]):
            return self.syms[j][2]
        return None

    def of_section(self, sec: dict, addr: int | None = None) -> tuple[str, str]:
        if ".ltrans" not in sec["src"]:
            return module_name(sec["src"]), module_group(sec["src"])
        m = re.match(r"^\.rodata\.(.+)\.str1\.\d+$", sec["name"])  # a function's string literals
        name = m.group(1) if m else self.symbol_at(sec["addr"] if addr is None else addr)
        files = self.files.get(_LTO_SUFFIX.sub("", name), set()) if name else set()
        if files:  # several: static functions of one name in several files, shown as "a.c|b.c"
            groups = {group_of_path(f) for f in files}
            return "|".join(sorted(f.rsplit("/", 1)[-1] for f in files)), groups.pop() if len(groups) == 1 else "?"
        return "?", "?"

    def of_addr(self, addr: int) -> tuple[str, str]:
        """Of the code at addr (input sections of .text)."""
        i = bisect.bisect_right(self.text_starts, addr) - 1
        if i >= 0 and addr < self.text[i]["addr"] + self.text[i]["size"]:
            return self.of_section(self.text[i], addr)
        return "?", "?"


def parse_map(path: Path) -> list[dict]:
    """Input sections of a GNU ld map: dicts with out (output section), name, addr, size, src."""
    text = path.read_text(errors="replace")
    start = text.find("Linker script and memory map")
    end = text.find("Cross Reference Table")
    body = text[start:end if end > 0 else len(text)].splitlines()
    secs = []
    out_sec = None
    pending = None
    rx_out = re.compile(r"^(\.[\w.]+)\s+0x([0-9a-fA-F]+)\s+0x([0-9a-fA-F]+)")
    rx_in = re.compile(r"^ (\.[^\s]+|COMMON)\s+0x([0-9a-fA-F]+)\s+0x([0-9a-fA-F]+)\s+(\S.*)$")
    rx_name = re.compile(r"^ (\.[^\s]+|COMMON)\s*$")
    rx_cont = re.compile(r"^\s+0x([0-9a-fA-F]+)\s+0x([0-9a-fA-F]+)\s+(\S.*)$")
    for line in body:
        m = rx_out.match(line)
        if m:
            out_sec = m.group(1)
            pending = None
            continue
        if re.match(r"^(\.[\w.]+)\s*$", line):  # long output section name alone on its line
            out_sec = line.strip()
            continue
        m = rx_in.match(line)
        if m:
            secs.append(dict(out=out_sec, name=m.group(1), addr=int(m.group(2), 16), size=int(m.group(3), 16),
                             src=m.group(4).strip()))
            pending = None
            continue
        m = rx_name.match(line)
        if m:
            pending = m.group(1)
            continue
        if pending:
            m = rx_cont.match(line)
            if m:
                secs.append(dict(out=out_sec, name=pending, addr=int(m.group(1), 16), size=int(m.group(2), 16),
                                 src=m.group(3).strip()))
            pending = None
    return [s for s in secs if s["size"] > 0 and not s["src"].startswith("load address")]


def output_sections(path: Path) -> dict:
    """Output sections of a GNU ld map: name -> (address, size)."""
    text = path.read_text(errors="replace")
    start = text.find("Linker script and memory map")
    end = text.find("Cross Reference Table")
    out = {}
    lines = text[start:end if end > 0 else len(text)].splitlines()
    for i, line in enumerate(lines):
        m = re.match(r"^(\.[\w.]+)\s+0x([0-9a-fA-F]+)\s+0x([0-9a-fA-F]+)", line)
        if not m and re.match(r"^(\.[\w.]+)\s*$", line) and i + 1 < len(lines):
            m2 = re.match(r"^\s+0x([0-9a-fA-F]+)\s+0x([0-9a-fA-F]+)", lines[i + 1])
            if m2:
                out[line.strip()] = (int(m2.group(1), 16), int(m2.group(2), 16))
            continue
        if m:
            out[m.group(1)] = (int(m.group(2), 16), int(m.group(3), 16))
    return out


def memory_figures(elf: Path, map_path: Path) -> dict:
    """Flash / SRAM / CCM use of ibb-firmware.elf per section and per module, from its map file
    (so that the figures exist, and show what overflows, even when the link failed)."""
    sections = {}
    flash = sram = ccm = data = ccm_data = stack_region = 0
    for name, (addr, size) in output_sections(map_path).items():
        if size == 0 or name == ".init_array":
            continue
        if FLASH_RANGE[0] <= addr < FLASH_RANGE[1]:
            flash += size
            sections[name] = {"region": "flash", "bytes": size}
        elif SRAM_RANGE[0] <= addr < 0x20100000:  # past the 40 KB end too: an overflowing link
            sram += size
            sections[name] = {"region": "sram", "bytes": size}
            if name == ".data":
                data = size
        elif CCM_RANGE[0] <= addr < CCM_RANGE[1]:
            ccm += size
            sections[name] = {"region": "ccm", "bytes": size}
            if name == ".stack":
                stack_region = size
            else:
                ccm_data += size  # CPU-only data above the stack: static RAM like .bss
    flash += data  # the initial values of .data are stored in flash
    sram_only = sram
    sram += ccm_data
    per_mod: dict[str, dict] = {}
    biggest: list = []
    at = Attributor(map_path, elf)
    for s in parse_map(map_path):
        if s["out"] is None or s["out"].startswith((".debug", ".comment", ".ARM.attr")):
            continue
        mod, grp = at.of_section(s)
        d = per_mod.setdefault(mod, {"group": grp, "text": 0, "rodata": 0, "data": 0, "bss": 0})
        if s["out"] in (".text", ".isr_vector", ".ARM.exidx"):
            d["rodata" if s["name"].startswith(".rodata") else "text"] += s["size"]
        elif s["out"] == ".data":
            d["data"] += s["size"]
        elif s["out"] in (".bss", ".noinit", ".ram_vectors", ".ccm_bss"):
            d["bss"] += s["size"]
            biggest.append((s["size"], f"{mod}:{s['name'].replace('.bss.', '')}"))
    for d in per_mod.values():
        d["flash"] = d["text"] + d["rodata"] + d["data"]
        d["ram"] = d["data"] + d["bss"]
    if elf.exists():
        nm = run(["arm-none-eabi-nm", elf]).stdout
        heap = sorted({h for h in HEAP_SYMBOLS if re.search(rf"^[0-9a-fA-F]+ [TtWw] {re.escape(h)}$", nm, re.M)})
    else:  # from the map: a linked allocator has its input sections in the memory map
        names = {s["name"] for s in parse_map(map_path)}
        heap = sorted({h for h in HEAP_SYMBOLS if f".text.{h}" in names})
    return {"flash_bytes": flash, "ram_static_bytes": sram, "ram_sram_bytes": sram_only, "ram_ccm_data_bytes": ccm_data,
            "stack_region_bytes": stack_region, "ccm_bytes": ccm, "sections": sections,
            "modules": per_mod, "heap_symbols": heap,
            "ram_biggest_objects": {n: sz for sz, n in sorted(biggest, reverse=True)[:8]}}


# ------------------------------------------------------------------------------------------------
# instruction profile

def profile_by_module(tbs, qemu_map: Path, elf: Path, n_epochs: int, pick=lambda tb: sum(tb[2])
                      ) -> tuple[dict, dict, dict]:
    """Instructions per module, per group and per function, divided by n_epochs; pick(tb) selects
    the executions (default: all epochs; tb[2][k]: epochs of kind k; tb[3][k]: worst epoch of kind k)."""
    at = Attributor(qemu_map, elf)
    funcs = sorted((a, n) for n, (a, sz, t) in nm_symbols(elf).items() if t in "Tt" and sz > 0)
    fstarts = [a for a, _ in funcs]
    by_mod: dict[str, float] = {}
    by_group: dict[str, float] = {}
    by_func: dict[str, float] = {}
    for tb in tbs:
        vaddr, n = tb[0], tb[1]
        ins = n * pick(tb)
        if ins == 0:
            continue
        mod, grp = at.of_addr(vaddr)
        by_mod[mod] = by_mod.get(mod, 0) + ins
        by_group[grp] = by_group.get(grp, 0) + ins
        j = bisect.bisect_right(fstarts, vaddr) - 1
        fn = funcs[j][1] if j >= 0 else "?"
        by_func[fn] = by_func.get(fn, 0) + ins
    norm = lambda d: {k: round(v / max(1, n_epochs)) for k, v in sorted(d.items(), key=lambda kv: -kv[1])}  # noqa
    return norm(by_mod), norm(by_group), norm(by_func)


# ------------------------------------------------------------------------------------------------
# static stack bound: -fstack-usage frames + the call graph of the disassembly

STACK_BUILD = ROOT / "build" / "perf-stack"
FPU_EXC_FRAME = 108  # Cortex-M4F exception entry with FPU context: 26 words + 4 bytes alignment


def ensure_stack_build() -> Path:
    """ibb-firmware.elf again, compiled with -fstack-usage (CFLAGS at configure time; same code).
    Linked with --noinhibit-exec, so that an image whose RAM overflows can still be analysed."""
    if not (STACK_BUILD / "build.ninja").exists():
        log("configuring stm32f303 with -fstack-usage in build/perf-stack")
        env = dict(os.environ, CFLAGS="-fstack-usage", LDFLAGS="-Wl,--noinhibit-exec")
        run(["cmake", "--preset", "stm32f303", "-B", STACK_BUILD], cwd=ROOT, env=env)
    run(["cmake", "--build", STACK_BUILD, "-j", "2"], cwd=ROOT)
    return STACK_BUILD / "ibb-firmware.elf"


def _su_frames(build: Path) -> dict:
    """function name -> (bytes, qualifier) from every .su file; static duplicates keep the largest."""
    frames: dict = {}
    for su in build.rglob("*.su"):
        for line in su.read_text().splitlines():
            p = line.split("\t")
            if len(p) != 3:
                continue
            fn = p[0].rsplit(":", 1)[-1]
            size = int(p[1])
            if fn not in frames or size > frames[fn][0]:
                frames[fn] = (size, p[2])
    return frames


_RX_FN = re.compile(r"^([0-9a-f]+) <([^>]+)>:$")
_RX_INS = re.compile(r"^\s+([0-9a-f]+):\s+(\S+)\s*(.*)$")


def _disassemble(elf: Path):
    """function -> dict(prologue bytes, direct callees, indirect call count) from objdump -d."""
    r = run(["arm-none-eabi-objdump", "-d", "--no-show-raw-insn", elf])
    funcs: dict = {}
    cur = None
    for line in r.stdout.splitlines():
        m = _RX_FN.match(line)
        if m:
            cur = m.group(2)
            funcs[cur] = {"addr": int(m.group(1), 16), "prologue": 0, "calls": set(), "indirect": 0, "n": 0,
                          "open": True}
            continue
        m = _RX_INS.match(line)
        if not m or cur is None:
            continue
        f = funcs[cur]
        op, args = m.group(2), m.group(3)
        f["n"] += 1
        if f["open"] and f["n"] <= 8:  # the prologue: pushes and stack adjustments before any branch
            if op in ("push", "push.w") or (op == "stmdb" and args.startswith("sp!")):
                f["prologue"] += 4 * _reg_count(args)
            elif op == "vpush":
                f["prologue"] += 8 * _reg_count(args)
            elif op in ("sub", "sub.w", "subw") and re.match(r"sp, (sp, )?#\d+", args):
                f["prologue"] += int(re.search(r"#(\d+)", args).group(1))
            elif op == "str.w" and re.match(r"lr, \[sp, #-(\d+)\]!", args):
                f["prologue"] += int(re.search(r"#-(\d+)", args).group(1))
            elif op.startswith("b"):
                f["open"] = False
        t = re.search(r"<([^>+]+)>$", args)
        if op in ("bl", "blx") and t:
            f["calls"].add(t.group(1))
        elif op in ("blx",) and not t:
            f["indirect"] += 1
        elif op in ("b", "b.w", "b.n") and t and t.group(1) != cur:
            f["calls"].add(t.group(1))  # tail call: counted as a call (conservative)
    return funcs


def _reg_count(args: str) -> int:
    regs = args[args.find("{") + 1:args.find("}")]
    n = 0
    for part in regs.split(","):
        part = part.strip()
        m = re.match(r"[rd](\d+)-[rd](\d+)", part)
        n += int(m.group(2)) - int(m.group(1)) + 1 if m else (1 if part else 0)
    return n


def _address_taken(elf: Path, funcs: dict) -> tuple[set, set]:
    """Functions whose address (Thumb bit set) is stored as a word in .text/.rodata/.data: the
    possible targets of indirect calls; and the ones in the vector table (exception entries)."""
    by_word = {(f["addr"] | 1): name for name, f in funcs.items()}
    taken, vectors = set(), set()
    r = run(["arm-none-eabi-objdump", "-s", "-j", ".isr_vector", "-j", ".text", "-j", ".data", elf])
    section = None
    for line in r.stdout.splitlines():
        if line.startswith("Contents of section"):
            section = line.split()[-1].rstrip(":")
            continue
        p = line.split()
        if len(p) < 2 or not re.fullmatch(r"[0-9a-f]+", p[0]):
            continue
        for g in p[1:5]:
            if not re.fullmatch(r"[0-9a-f]{8}", g):
                break
            w = int.from_bytes(bytes.fromhex(g), "little")
            if w in by_word:
                (vectors if section == ".isr_vector" else taken).add(by_word[w])
    return taken - vectors, vectors


def _family(mod: str) -> str:
    """Modules whose function tables may call each other: console_*.c are one family."""
    return "console" if mod.startswith("console") else mod


def static_stack(elf: Path, build: Path, map_path: Path | None = None) -> dict:
    """Worst-case stack by the call graph: each function's frame (.su, else its prologue) plus its
    deepest callee. An indirect call may reach an address-taken function of the board (the HAL
    bus/clock/flash functions and the application sinks, hal/stm32f303) or of its own module family
    (tables inside a module, the console's command table); without types a pointer could otherwise
    reach every target. Exception entries add their worst path and the FPU exception frame on top
    of the main path (one level of nesting)."""
    su = _su_frames(build)
    funcs = _disassemble(elf)
    taken_all, vectors = _address_taken(elf, funcs)
    mod_of: dict = {}
    grp_of: dict = {}
    if map_path is not None and map_path.exists():
        at = Attributor(map_path, elf)
        for fn, f in funcs.items():
            mod, grp = at.of_addr(f["addr"])
            if mod != "?":
                mod_of[fn] = mod
                grp_of[fn] = grp

    def targets(caller: str) -> set:
        if not mod_of:
            return taken_all
        fam = _family(mod_of.get(caller, "?"))
        return {t for t in taken_all if grp_of.get(t) == "board" or _family(mod_of.get(t, "")) == fam}

    taken = taken_all
    frame = {n: (su[n][0] if n in su else f["prologue"]) for n, f in funcs.items()}
    memo: dict = {}
    notes = {"recursion": set(), "unknown": set(), "dynamic": sorted(n for n, v in su.items() if v[1] != "static")}

    def depth(fn, stack, indirect=True):
        """(bytes, path). Indirect calls reach the address-taken functions, whose own indirect calls
        are not followed again (without types every pointer would reach every target)."""
        key = (fn, indirect)
        if key in memo:
            return memo[key]
        if fn in stack:
            notes["recursion"].add(fn)
            return 0, [fn + " (recursion)"]
        f = funcs.get(fn)
        if f is None:
            notes["unknown"].add(fn)
            return 0, [fn]
        best, path = 0, []
        for c in f["calls"]:
            d, p = depth(c, stack | {fn}, indirect)
            if d > best:
                best, path = d, p
        if f["indirect"] and indirect:
            for c in targets(fn):
                d, p = depth(c, stack | {fn}, False)
                if d > best:
                    best, path = d, ["(indirect)"] + p
        memo[key] = (frame[fn] + best, [fn] + path)
        return memo[key]

    res = {}

    def named(root: str) -> str | None:
        """The function of that source name (LTO may have renamed it: ibb_app_epoch.constprop.0)."""
        if root in funcs:
            return root
        return next((fn for fn in funcs if _LTO_SUFFIX.sub("", fn) == root), None)

    epoch_fn = named("ibb_app_epoch")
    # the epoch without the console (its commands run inside the epoch when a line arrives)
    saved = {fn: set(f["calls"]) for fn, f in funcs.items()}
    console_fns = {fn for fn in funcs if _family(mod_of.get(fn, "")) == "console"}
    if console_fns and epoch_fn is not None:
        for f in funcs.values():
            f["calls"] -= console_fns
        keep_targets = targets
        targets = lambda caller: keep_targets(caller) - console_fns  # noqa: E731
        res["stack_static_epoch_without_console_bytes"] = depth(epoch_fn, frozenset())[0]
        res["stack_static_epoch_without_console_path"] = depth(epoch_fn, frozenset())[1]
        targets = keep_targets
        for fn, c in saved.items():
            funcs[fn]["calls"] = c
        memo.clear()
    for root in ("ibb_app_epoch", "ibb_app_init", "main"):
        fn = named(root)
        if fn is not None:
            d, p = depth(fn, frozenset())
            res[f"stack_static_{root}_bytes"] = d
            if root == "main":
                res["stack_static_main_path"] = p
    isr = [(depth(v, frozenset())[0], v) for v in vectors if v != "Reset_Handler"]
    isr_max = max(isr) if isr else (0, None)
    res["stack_static_isr_max_bytes"] = isr_max[0] + FPU_EXC_FRAME
    res["stack_static_isr_max_handler"] = isr_max[1]
    res["stack_static_bound_bytes"] = res.get("stack_static_main_bytes", 0) + res["stack_static_isr_max_bytes"]
    res["stack_static_indirect_targets"] = len(taken)
    res["stack_static_recursion"] = sorted(notes["recursion"])
    res["stack_static_dynamic_frames"] = notes["dynamic"]
    return res


# ------------------------------------------------------------------------------------------------
# ARM vs host comparison (also used by tools/tests/test_qemu_equiv.py)

def read_track(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _pos_diff_m(a: dict, b: dict, klat="lat_deg", klon="lon_deg", kh="h_m") -> float:
    la, lb = float(a[klat]), float(b[klat])
    dn = math.radians(lb - la) * EARTH_R
    de = math.radians(float(b[klon]) - float(a[klon])) * EARTH_R * math.cos(math.radians(la))
    dh = float(b[kh]) - float(a[kh])
    return math.sqrt(dn * dn + de * de + dh * dh)


def compare_outputs(dir_a: Path, dir_b: Path) -> dict:
    """Track rows and events of two replays (a = host, b = ARM): row and event alignment, state and
    epoch mismatches, and the largest position difference in metres (3-D, local tangent plane)."""
    ta, tb = read_track(dir_a / "track.csv"), read_track(dir_b / "track.csv")
    res = {"track_rows": [len(ta), len(tb)], "time_mismatches": 0, "state_mismatches": 0, "rows_with_position": 0,
           "max_pos_diff_m": 0.0, "max_speed_diff_mps": 0.0}
    for a, b in zip(ta, tb):
        if a["t_s"] != b["t_s"]:
            res["time_mismatches"] += 1
        if a["state"] != b["state"]:
            res["state_mismatches"] += 1
            continue
        if a["lat_deg"] and b["lat_deg"]:
            res["rows_with_position"] += 1
            res["max_pos_diff_m"] = max(res["max_pos_diff_m"], _pos_diff_m(a, b))
            res["max_speed_diff_mps"] = max(res["max_speed_diff_mps"],
                                            abs(float(a["speed_mps"]) - float(b["speed_mps"])))
    ea = json.loads((dir_a / "events.json").read_text())
    eb = json.loads((dir_b / "events.json").read_text())
    res["events"] = [len(ea), len(eb)]
    res["event_mismatches"] = 0
    res["event_max_pos_diff_m"] = 0.0
    res["event_max_delta_v_diff_kmh"] = 0.0
    for a, b in zip(ea, eb):
        if any(a[k] != b[k] for k in ("event_no", "t_s", "trigger_t_s", "end_t_s", "nav_state", "trigger")):
            res["event_mismatches"] += 1
            continue
        if a["lat_deg"] is not None and b["lat_deg"] is not None:
            res["event_max_pos_diff_m"] = max(res["event_max_pos_diff_m"], _pos_diff_m(a, b))
        res["event_max_delta_v_diff_kmh"] = max(res["event_max_delta_v_diff_kmh"],
                                                abs(a["delta_v_kmh"] - b["delta_v_kmh"]))
    return res


# ------------------------------------------------------------------------------------------------
# host figures

def host_cpu_speed(sim: Path, log_path: Path, out_dir: Path, runs: int = 3) -> dict:
    """Epochs per second of CPU time (user + system) of ibb-sim replaying log_path: best of `runs`."""
    import resource

    best = None
    for _ in range(runs):
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        run([sim, "replay", log_path, "--out", out_dir, "--quiet", "--no-progress"], cwd=ROOT)
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
        best = cpu if best is None else min(best, cpu)
    s = json.loads((out_dir / "summary.json").read_text())
    return {"host_cpu_s": round(best, 3),
            "host_epochs_per_s": round(s["epochs"] / best) if best > 0 else None,
            "host_realtime_factor": round(s["duration_s"] / best) if best > 0 else None}


LIBM_FUNCS = ("sinf", "cosf", "atan2f", "expf", "logf", "sqrtf", "asinf")
# firmware/util/ibb_math on the same arguments (libm_cmp.c's last columns): expected 0 everywhere.
IBB_MATH_FUNCS = ("ibb_sinf", "ibb_cosf", "ibb_atan2f", "ibb_expf", "ibb_sin", "ibb_cos")


def libm_differences() -> dict:
    """Fraction of 50,000 fixed arguments on which newlib (QEMU) and the host libm give a different
    float for each function (tools/qemu/libm_cmp.c): the known source of ARM/host differences."""
    host = PLUGIN_DIR / "libm_cmp"
    arm = QEMU_BUILD / "ibb-qemu-libm.elf"
    h = run([host]).stdout.split()
    r = subprocess.run([QEMU, "-M", "mps2-an386", "-cpu", "cortex-m4", "-nographic", "-monitor", "none", "-serial",
                        "none", "-semihosting-config", "enable=on,target=native", "-kernel", str(arm)],
                       capture_output=True, text=True, timeout=600)
    if r.returncode != 0:
        raise BenchError(f"{arm} exited {r.returncode}: {r.stderr.strip()[-200:]}")
    a = r.stdout.split()
    if len(a) != len(h) or not h:
        raise BenchError(f"libm comparison: {len(h)} host values, {len(a)} ARM values")
    funcs = LIBM_FUNCS + IBB_MATH_FUNCS
    n = len(funcs)
    if len(h) % n:
        raise BenchError(f"libm comparison: {len(h)} values, not a multiple of {n}")
    rows = len(h) // n
    return {f: round(sum(1 for i in range(rows) if h[i * n + k] != a[i * n + k]) / rows, 4)
            for k, f in enumerate(funcs)}


def callgrind_per_epoch(sim: Path, log_path: Path, out_dir: Path) -> dict | None:
    """x86 instructions per epoch inside ibb_app_epoch (callgrind --toggle-collect), or None without valgrind."""
    if shutil.which("valgrind") is None:
        return None
    out_dir.mkdir(parents=True, exist_ok=True)
    cg = out_dir / "callgrind.out"
    run(["valgrind", "--tool=callgrind", "--toggle-collect=ibb_app_epoch", f"--callgrind-out-file={cg}",
         sim, "replay", log_path, "--out", out_dir, "--quiet", "--no-progress"], cwd=ROOT)
    total = None
    for line in cg.read_text().splitlines():
        if line.startswith(("summary:", "totals:")):
            total = int(line.split()[1])
    epochs = json.loads((out_dir / "summary.json").read_text())["epochs"]
    return {"host_callgrind_insn_per_epoch": round(total / epochs) if total and epochs else None,
            "callgrind_epochs": epochs}


# ------------------------------------------------------------------------------------------------

def arm_run(lp: Path, tag: str, elf: Path, extra=()) -> dict:
    """One QEMU replay with instruction counting: summary, per-epoch kinds and counts, TB profile."""
    od = BENCH_DIR / f"perf-arm-{tag}"
    pl_out = BENCH_DIR / f"perf-arm-{tag}.insn.txt"
    log(f"QEMU replay of {lp.name} with instruction counting {' '.join(extra)}")
    summ = run_qemu(lp, od, elf, plugin_out=pl_out, extra=extra)
    kinds, counts, tbs, worst = read_plugin_output(pl_out)
    if len(counts) != summ["epochs"]:
        raise BenchError(f"plugin counted {len(counts)} epochs, the image ran {summ['epochs']}")
    return {"dir": od, "summary": summ, "kinds": kinds, "counts": counts, "tbs": tbs, "worst": worst}


def worst_epoch_modules(run_: dict, kind: str, elf: Path, top: int = 8) -> dict:
    """Cost by module of the most expensive epoch of a kind."""
    k = KINDS.index(kind)
    if k not in run_["worst"]:
        return {}
    by_mod = profile_by_module(run_["tbs"], QEMU_MAP, elf, 1, pick=lambda tb: tb[3][k])[0]
    return dict(list(by_mod.items())[:top])


def kind_figures(run_: dict, prefix: str = "arm_insn") -> dict:
    fig = {}
    for i, k in enumerate(KINDS):
        v = [c for kk, c in zip(run_["kinds"], run_["counts"]) if kk == i]
        fig[f"{prefix}_{k}_epochs"] = len(v)
        fig[f"{prefix}_{k}_epoch_mean"] = round(sum(v) / len(v)) if v else None
        fig[f"{prefix}_{k}_epoch_p99"] = round(percentile(v, 99)) if v else None
        fig[f"{prefix}_{k}_epoch_max"] = max(v) if v else None
    return fig


def erase_gaps(summary: dict, events_path: Path) -> float | None:
    """Smallest time between a page erase and an event's measuring window [t_s, end_t_s] (s)."""
    ev = json.loads(events_path.read_text())
    er = summary["flash"]["erase_t_s"]
    if not er or not ev:
        return None
    gaps = []
    for t in er:
        for e in ev:
            lo, hi = e["t_s"], e["end_t_s"]
            gaps.append(0.0 if lo <= t <= hi else min(abs(t - lo), abs(t - hi)))
    return round(min(gaps), 3)


def suite(seed: int, quick: bool) -> dict:
    """Instruction counts per epoch on the Cortex-M4F (QEMU), flash/RAM/stack, host speed, ARM vs host."""
    name = "demo" if quick else "harsh"
    lp = bench.scenario(name, seed)
    sim = bench.ensure_sim()
    elf = ensure_qemu_image()
    ensure_plugin()
    log("building stm32f303 (map file, heap check)")
    stm32_error = None
    try:
        build_preset("stm32f303")
    except BenchError as e:  # e.g. a region overflow: the map file still says what is in it
        stm32_error = str(e)
        log(f"stm32f303 build failed; memory figures from its map file: {stm32_error[-200:]}")

    fig: dict = {"scenario": name, "seed": seed}
    # 2. ARM run of the bench log with the plugin
    main_run = arm_run(lp, f"{name}-{seed}", elf)
    counts, s_arm = main_run["counts"], main_run["summary"]
    fig["arm_epochs"] = len(counts)
    fig["arm_insn_per_epoch_mean"] = round(sum(counts) / len(counts))
    fig["arm_insn_per_epoch_p99"] = round(percentile(counts, 99))
    fig["arm_insn_per_epoch_max"] = max(counts)
    fig.update(kind_figures(main_run))
    by_mod, by_group, by_func = profile_by_module(main_run["tbs"], QEMU_MAP, elf, len(counts))
    fig["arm_insn_hal_model_per_epoch_mean"] = by_group.get("hal_host_models", 0.0)
    fig["arm_insn_per_epoch_by_group"] = by_group
    fig["arm_insn_per_epoch_by_module"] = dict(list(by_mod.items())[:15])
    fig["arm_insn_per_epoch_top_functions"] = dict(list(by_func.items())[:15])
    fig["arm_gnss_worst_epoch_by_module"] = worst_epoch_modules(main_run, "gnss", elf)
    fig["stack_qemu_epoch_peak_bytes"] = s_arm["stack"]["epoch_peak_bytes"]
    fig["stack_qemu_init_peak_bytes"] = s_arm["stack"]["init_peak_bytes"]
    fig["stack_qemu_window_exceeded"] = s_arm["stack"]["window_exceeded"]
    fig["qemu_wall_s"] = round(s_arm["wall_s"], 1)

    # 3. same log on x86
    od_host = BENCH_DIR / f"perf-host-{name}-{seed}"
    bench.replay(lp, od_host)
    cmp = compare_outputs(od_host, main_run["dir"])
    fig["arm_host_max_pos_diff_m"] = cmp["max_pos_diff_m"]
    fig["arm_host_event_max_pos_diff_m"] = cmp["event_max_pos_diff_m"]
    fig["arm_host_track_rows"] = cmp["track_rows"]
    fig["arm_host_state_mismatches"] = cmp["state_mismatches"]
    fig["arm_host_events"] = cmp["events"]
    fig["arm_host_event_mismatches"] = cmp["event_mismatches"]
    fig["libm_newlib_vs_host_differ_fraction"] = libm_differences()

    # event records: a log with collisions, so the record store programs flash; with --dirty-flash
    # (old data in every page but the first) so that it must erase pages too
    rec_name = "demo" if quick else "crash-suite"
    rec_run = arm_run(bench.scenario(rec_name, seed), f"{rec_name}-{seed}-dirty", elf, extra=("--dirty-flash",))
    rs = rec_run["summary"]
    fig["record_scenario"] = rec_name
    fig["record_events"] = rs["events"]
    fig.update(kind_figures(rec_run, "record_insn"))
    fig["record_insn_per_epoch_max"] = max(rec_run["counts"])
    fig["record_flash_worst_epoch_by_module"] = worst_epoch_modules(rec_run, "flash", elf)
    fig["record_erase_worst_epoch_by_module"] = worst_epoch_modules(rec_run, "erase", elf)
    fig["flash_program_calls"] = rs["flash"]["program_calls"]
    fig["flash_program_bytes"] = rs["flash"]["program_bytes"]
    fig["flash_erase_calls"] = rs["flash"]["erase_calls"]
    fig["flash_erase_min_gap_to_event_s"] = erase_gaps(rs, rec_run["dir"] / "events.json")
    fig["arm_insn_worst_epoch_max"] = max(fig["arm_insn_per_epoch_max"], fig["record_insn_per_epoch_max"])
    if rec_name != name:
        od_h2 = BENCH_DIR / f"perf-host-{rec_name}-{seed}"
        bench.replay(bench.scenario(rec_name, seed), od_h2)
        c2 = compare_outputs(od_h2, rec_run["dir"])
        fig["record_arm_host_max_pos_diff_m"] = c2["max_pos_diff_m"]
        fig["record_arm_host_event_max_pos_diff_m"] = c2["event_max_pos_diff_m"]
        fig["record_arm_host_events"] = c2["events"]
        fig["record_arm_host_event_mismatches"] = c2["event_mismatches"]
        fig["record_arm_host_state_mismatches"] = c2["state_mismatches"]
        fig["arm_host_max_pos_diff_m"] = max(fig["arm_host_max_pos_diff_m"], c2["max_pos_diff_m"])

    # 4. memory of the product image
    if not STM32_MAP.exists():
        raise BenchError(f"{STM32_MAP} missing: {stm32_error}")
    stack_elf = None
    if stm32_error is not None:
        try:  # the same code linked regardless of the overflow, for the heap check by symbol
            stack_elf = ensure_stack_build()
        except BenchError:
            stack_elf = Path("/nonexistent")
    mem = memory_figures(STM32_ELF if stm32_error is None else stack_elf, STM32_MAP)
    fig["stm32_build_error"] = re.findall(r"region `\w+' overflowed by \d+ bytes", stm32_error or "") or stm32_error
    fig["ram_biggest_objects"] = mem["ram_biggest_objects"]
    fig["flash_bytes"] = mem["flash_bytes"]
    fig["ram_static_bytes"] = mem["ram_static_bytes"]
    fig["ram_sram_bytes"] = mem["ram_sram_bytes"]            # SRAM part of ram_static_bytes
    fig["ram_ccm_data_bytes"] = mem["ram_ccm_data_bytes"]    # CCM data part (above the stack)
    fig["stack_region_bytes"] = mem["stack_region_bytes"]    # the stack's reserved CCM
    fig["ccm_bytes"] = mem["ccm_bytes"]
    fig["heap_linked"] = bool(mem["heap_symbols"])
    fig["heap_symbols"] = mem["heap_symbols"]
    fig["sections"] = {k: v["bytes"] for k, v in mem["sections"].items()}
    mods = sorted(mem["modules"].items(), key=lambda kv: -kv[1]["flash"])
    fig["flash_by_module"] = {k: v["flash"] for k, v in mods[:15]}
    fig["ram_by_module"] = {k: v["ram"] for k, v in sorted(mem["modules"].items(), key=lambda kv: -kv[1]["ram"])[:10]
                            if v["ram"]}

    # stack: the static bound of the product image (its own HAL, interrupts) and the painting
    # measurement under QEMU (host models under the drivers); stack_peak_bytes is the larger
    try:
        st = static_stack(ensure_stack_build(), STACK_BUILD, STACK_BUILD / "ibb-firmware.map")
    except BenchError as e:
        st = {"stack_static_bound_bytes": None, "stack_static_error": str(e)[-300:]}
    fig.update(st)
    fig["stack_peak_bytes"] = max(v for v in (st["stack_static_bound_bytes"], fig["stack_qemu_epoch_peak_bytes"],
                                              fig["stack_qemu_init_peak_bytes"]) if v is not None)
    # the stack region must hold the peak (an overflow runs off the bottom of CCM and faults)
    fig["stack_region_margin_bytes"] = (fig["stack_region_bytes"] - fig["stack_peak_bytes"]
                                        if fig["stack_region_bytes"] else None)

    # 5. host speed: wall clock (the replay suite, best of 3) and CPU time of the process (best of
    # 3), which is what one core does even when other jobs share the machine
    rep = bench.suite_replay(seed, quick)
    fig["host_wall_epochs_per_s"] = rep["host_epochs_per_s"]
    fig["host_wall_realtime_factor"] = rep["host_realtime_factor"]
    fig["host_replay_scenario"] = rep["scenario"]
    cpu = host_cpu_speed(sim, bench.scenario("harsh", seed, 10 if quick else None), BENCH_DIR / f"perf-cpu-{seed}")
    fig.update(cpu)
    cg = callgrind_per_epoch(sim, bench.scenario("demo", seed), BENCH_DIR / f"perf-callgrind-{seed}")
    if cg:
        fig.update(cg)
        fig["callgrind_scenario"] = "demo"
    else:
        fig["host_callgrind_insn_per_epoch"] = None
        fig["host_callgrind_note"] = "valgrind not installed (apt install valgrind)"
    return fig


# ------------------------------------------------------------------------------------------------
# the budget table of docs/performance.md, from a `./tools/bench perf --json` output

TARGETS = (  # key, target, unit, comparison
    ("arm_insn_per_epoch_mean", 20000, "instructions", "<="),
    ("arm_insn_per_epoch_p99", None, "instructions", ""),
    ("arm_insn_per_epoch_max", 120000, "instructions", "<="),
    ("arm_insn_gnss_epoch_max", 120000, "instructions", "<="),
    ("record_insn_flash_epoch_max", 120000, "instructions", "<="),
    ("record_insn_erase_epoch_max", 120000, "instructions", "<="),
    ("flash_bytes", 96 * 1024, "B", "<="),
    ("ram_static_bytes", 24 * 1024, "B", "<="),
    ("stack_peak_bytes", 4096, "B", "<="),
    ("stack_region_margin_bytes", 0, "B", ">="),
    ("heap_linked", False, "", "=="),
    ("host_epochs_per_s", None, "epochs/s", ""),
    ("host_realtime_factor", 5000, "x", ">="),
    ("host_callgrind_insn_per_epoch", None, "x86 instructions", ""),
    ("arm_host_max_pos_diff_m", 0.01, "m", "<="),
)


def _num(v) -> str:
    if isinstance(v, float) and abs(v) < 1:
        return f"{v:.3g}"
    if isinstance(v, float):
        return f"{v:,.1f}"
    return f"{v:,}"


def markdown_table(fig: dict) -> str:
    rows = ["| key | measured | target | |", "|---|---|---|---|"]
    for key, target, unit, op in TARGETS:
        v = fig.get(key)
        if v is None:
            verdict = "not measured"
        elif target is None:
            verdict = ""
        elif op == "<=":
            verdict = "ok" if v <= target else f"MISSED by {_num(v - target)} {unit}"
        elif op == ">=":
            verdict = "ok" if v >= target else f"MISSED by {_num(target - v)} {unit}"
        else:
            verdict = "ok" if v == target else "MISSED"
        vs = "-" if v is None else (str(v) if isinstance(v, bool) else _num(v))
        ts = "" if target is None else (f"{op} {target:,}" if isinstance(target, int) and not isinstance(target, bool)
                                        else f"{op} {target}")
        rows.append(f"| `{key}` | {vs} {unit if not isinstance(v, bool) else ''} | {ts} | {verdict} |")
    return "\n".join(rows)


def memory_report(build: Path, top: int = 30) -> str:
    """Flash and static RAM of the ibb-firmware.elf in a build directory, per module (text)."""
    elf, mp = build / "ibb-firmware.elf", build / "ibb-firmware.map"
    if not mp.exists():
        raise BenchError(f"{mp}: no map file (build the stm32f303 preset there first)")
    m = memory_figures(elf, mp)
    lines = [f"flash_bytes {m['flash_bytes']}  ram_static_bytes {m['ram_static_bytes']} (SRAM {m['ram_sram_bytes']}"
             f" + CCM data {m['ram_ccm_data_bytes']})  stack region {m['stack_region_bytes']}",
             f"{'module':32s} {'group':16s} {'flash':>7s} {'text':>7s} {'rodata':>7s} {'ram':>7s}"]
    for k, d in sorted(m["modules"].items(), key=lambda kv: -kv[1]["flash"])[:top]:
        lines.append(f"{k:32s} {d['group']:16s} {d['flash']:7d} {d['text']:7d} {d['rodata']:7d} {d['ram']:7d}")
    lines.append("largest static RAM objects: " + ", ".join(f"{n} {sz}" for n, sz in m["ram_biggest_objects"].items()))
    return "\n".join(lines)


if __name__ == "__main__":
    # .venv/bin/python tools/ibb/bench_perf.py PERF.json          -> the markdown table of that run
    # .venv/bin/python tools/ibb/bench_perf.py --memory BUILD_DIR  -> flash/RAM per module of its image
    import sys

    if len(sys.argv) == 3 and sys.argv[1] == "--memory":
        try:
            print(memory_report(Path(sys.argv[2])))
        except BenchError as e:
            print(f"bench_perf: {e}", file=sys.stderr)
            sys.exit(2)
    elif len(sys.argv) == 2 and not sys.argv[1].startswith("-"):
        print(markdown_table(json.loads(Path(sys.argv[1]).read_text())))
    else:
        print("usage: bench_perf.py PERF.json | --memory BUILD_DIR", file=sys.stderr)
        sys.exit(2)
