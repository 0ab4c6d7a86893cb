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
import re
import shutil
import subprocess
import time
from pathlib import Path

from ibb import bench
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
MARKERS = ("ibb_qemu_epoch_begin", "ibb_qemu_epoch_end_imu", "ibb_qemu_epoch_end_gnss", "ibb_qemu_epoch_end_flash")
KINDS = ("imu", "gnss", "flash")
HEAP_SYMBOLS = ("malloc", "free", "calloc", "realloc", "_sbrk", "_sbrk_r", "_malloc_r", "_free_r", "_calloc_r",
                "_realloc_r")
# STM32F303VC regions (hal/stm32f303/stm32f303.ld)
FLASH_RANGE = (0x08000000, 0x08038000)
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
                 track_hz: float | None = None) -> list:
    args = ["ibb-qemu", log_path, out_dir] + (["--track-hz", f"{track_hz:g}"] if track_hz else [])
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
                f"end_flash={a[MARKERS[3]]},out={_sh_arg(plugin_out)}"]
    return cmd


def run_qemu(log_path: Path, out_dir: Path, elf: Path = QEMU_ELF, plugin_out: Path | None = None,
             timeout: float = 3600) -> dict:
    """Replay log_path with ibb-qemu.elf; returns its summary.json plus wall_s and the console text."""
    out_dir.mkdir(parents=True, exist_ok=True)
    for f in ("track.csv", "events.json", "summary.json"):
        (out_dir / f).unlink(missing_ok=True)
    cmd = qemu_command(Path(log_path).resolve(), out_dir.resolve(), elf, plugin_out)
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
    """(kinds, counts, tbs): per-epoch kind indices and instruction counts, and (vaddr, insns, execs)."""
    kinds, counts, tbs = [], [], []
    header = ""
    with open(path) as f:
        for line in f:
            if line.startswith("E "):
                _, k, c = line.split()
                kinds.append(int(k))
                counts.append(int(c))
            elif line.startswith("T "):
                _, a, n, e = line.split()
                tbs.append((int(a, 16), int(n), int(e)))
            elif line.startswith("#"):
                header = line
    m = re.search(r"unbalanced (\d+) oom (\d+)", header)
    if not m or m.group(1) != "0" or m.group(2) != "0":
        raise BenchError(f"{path}: plugin output is not clean ({header.strip()!r})")
    return kinds, counts, tbs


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


def memory_figures(elf: Path, map_path: Path) -> dict:
    """Flash / SRAM / CCM use of ibb-firmware.elf per section (size -A) and per module (map)."""
    r = run(["arm-none-eabi-size", "-A", "-d", elf])
    sections = {}
    flash = sram = ccm = data = 0
    for line in r.stdout.splitlines():
        m = re.match(r"^(\.[\w.]+)\s+(\d+)\s+(\d+)", line)
        if not m:
            continue
        name, size, addr = m.group(1), int(m.group(2)), int(m.group(3))
        if size == 0 or name == ".init_array":
            continue
        if FLASH_RANGE[0] <= addr < FLASH_RANGE[1]:
            flash += size
            sections[name] = {"region": "flash", "bytes": size}
        elif SRAM_RANGE[0] <= addr < SRAM_RANGE[1]:
            sram += size
            sections[name] = {"region": "sram", "bytes": size}
            if name == ".data":
                data = size
        elif CCM_RANGE[0] <= addr < CCM_RANGE[1]:
            ccm += size
            sections[name] = {"region": "ccm", "bytes": size}
    flash += data  # the initial values of .data are stored in flash
    per_mod: dict[str, dict] = {}
    for s in parse_map(map_path):
        if s["out"] in (".ARM.attributes", ".comment", ".debug_info") or s["out"] is None:
            continue
        if s["out"].startswith((".debug", ".comment", ".ARM.attr")):
            continue
        mod = module_name(s["src"])
        d = per_mod.setdefault(mod, {"group": module_group(s["src"]), "text": 0, "rodata": 0, "data": 0, "bss": 0})
        if s["out"] in (".text", ".isr_vector", ".ARM.exidx"):
            d["rodata" if s["name"].startswith(".rodata") else "text"] += s["size"]
        elif s["out"] == ".data":
            d["data"] += s["size"]
        elif s["out"] in (".bss", ".noinit", ".ram_vectors"):
            d["bss"] += s["size"]
    for d in per_mod.values():
        d["flash"] = d["text"] + d["rodata"] + d["data"]
        d["ram"] = d["data"] + d["bss"]
    nm = run(["arm-none-eabi-nm", elf]).stdout
    heap = sorted({s for s in HEAP_SYMBOLS if re.search(rf"^[0-9a-fA-F]+ [TtWw] {re.escape(s)}$", nm, re.M)})
    return {"flash_bytes": flash, "ram_static_bytes": sram, "ccm_bytes": ccm, "sections": sections,
            "modules": per_mod, "heap_symbols": heap}


# ------------------------------------------------------------------------------------------------
# instruction profile

def profile_by_module(tbs, qemu_map: Path, elf: Path, n_epochs: int) -> tuple[dict, dict, dict]:
    """Instructions inside epochs per module, per group and per function (means per epoch)."""
    secs = sorted((s for s in parse_map(qemu_map) if s["out"] == ".text" and s["name"].startswith(".text")),
                  key=lambda s: s["addr"])
    starts = [s["addr"] for s in secs]
    funcs = sorted((a, n) for n, (a, sz, t) in nm_symbols(elf).items() if t in "Tt" and sz > 0)
    fstarts = [a for a, _ in funcs]
    by_mod: dict[str, float] = {}
    by_group: dict[str, float] = {}
    by_func: dict[str, float] = {}
    for vaddr, n, execs in tbs:
        ins = n * execs
        i = bisect.bisect_right(starts, vaddr) - 1
        if i >= 0 and vaddr < secs[i]["addr"] + secs[i]["size"]:
            mod, grp = module_name(secs[i]["src"]), module_group(secs[i]["src"])
        else:
            mod, grp = "?", "?"
        by_mod[mod] = by_mod.get(mod, 0) + ins
        by_group[grp] = by_group.get(grp, 0) + ins
        j = bisect.bisect_right(fstarts, vaddr) - 1
        fn = funcs[j][1] if j >= 0 else "?"
        by_func[fn] = by_func.get(fn, 0) + ins
    norm = lambda d: {k: round(v / max(1, n_epochs), 1) for k, v in sorted(d.items(), key=lambda kv: -kv[1])}
    return norm(by_mod), norm(by_group), norm(by_func)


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
    return {"host_callgrind_insn_per_epoch": round(total / epochs, 1) if total and epochs else None,
            "callgrind_epochs": epochs}


# ------------------------------------------------------------------------------------------------

def suite(seed: int, quick: bool) -> dict:
    """Instruction counts per epoch on the Cortex-M4F (QEMU), flash/RAM/stack, host speed, ARM vs host."""
    name = "demo" if quick else "harsh"
    lp = bench.scenario(name, seed)
    sim = bench.ensure_sim()
    elf = ensure_qemu_image()
    ensure_plugin()
    log("building stm32f303 (map file, heap check)")
    build_preset("stm32f303")

    fig: dict = {"scenario": name, "seed": seed}
    # 2. ARM run with the plugin
    od_arm = BENCH_DIR / f"perf-arm-{name}-{seed}"
    pl_out = od_arm.with_suffix(".insn.txt")
    log(f"QEMU replay of {name} with instruction counting")
    s_arm = run_qemu(lp, od_arm, elf, plugin_out=pl_out)
    kinds, counts, tbs = read_plugin_output(pl_out)
    if len(counts) != s_arm["epochs"]:
        raise BenchError(f"plugin counted {len(counts)} epochs, the image ran {s_arm['epochs']}")
    by_kind = {k: [c for kk, c in zip(kinds, counts) if kk == i] for i, k in enumerate(KINDS)}
    fig["arm_epochs"] = len(counts)
    fig["arm_insn_per_epoch_mean"] = round(sum(counts) / len(counts), 1)
    fig["arm_insn_per_epoch_p99"] = round(percentile(counts, 99), 1)
    fig["arm_insn_per_epoch_max"] = max(counts)
    for k in KINDS:
        v = by_kind[k]
        fig[f"arm_{k}_epochs"] = len(v)
        fig[f"arm_insn_{k}_epoch_mean"] = round(sum(v) / len(v), 1) if v else None
        fig[f"arm_insn_{k}_epoch_p99"] = round(percentile(v, 99), 1) if v else None
        fig[f"arm_insn_{k}_epoch_max"] = max(v) if v else None
    by_mod, by_group, by_func = profile_by_module(tbs, QEMU_MAP, elf, len(counts))
    fig["arm_insn_hal_model_per_epoch_mean"] = by_group.get("hal_host_models", 0.0)
    fig["arm_insn_per_epoch_by_group"] = by_group
    fig["arm_insn_per_epoch_by_module"] = dict(list(by_mod.items())[:15])
    fig["arm_insn_per_epoch_top_functions"] = dict(list(by_func.items())[:15])
    fig["stack_peak_bytes"] = max(s_arm["stack"]["epoch_peak_bytes"], s_arm["stack"]["init_peak_bytes"])
    fig["stack_epoch_peak_bytes"] = s_arm["stack"]["epoch_peak_bytes"]
    fig["stack_init_peak_bytes"] = s_arm["stack"]["init_peak_bytes"]
    fig["stack_window_exceeded"] = s_arm["stack"]["window_exceeded"]
    fig["flash_write_epochs"] = s_arm["flash"]["epochs_with_flash_ops"]
    fig["flash_program_calls"] = s_arm["flash"]["program_calls"]
    fig["flash_erase_calls"] = s_arm["flash"]["erase_calls"]
    fig["qemu_wall_s"] = round(s_arm["wall_s"], 1)

    # 3. same log on x86
    od_host = BENCH_DIR / f"perf-host-{name}-{seed}"
    bench.replay(lp, od_host)
    cmp = compare_outputs(od_host, od_arm)
    fig["arm_host_max_pos_diff_m"] = cmp["max_pos_diff_m"]
    fig["arm_host_event_max_pos_diff_m"] = cmp["event_max_pos_diff_m"]
    fig["arm_host_track_rows"] = cmp["track_rows"]
    fig["arm_host_state_mismatches"] = cmp["state_mismatches"]
    fig["arm_host_events"] = cmp["events"]
    fig["arm_host_event_mismatches"] = cmp["event_mismatches"]

    # 4. memory of the product image
    mem = memory_figures(STM32_ELF, STM32_MAP)
    fig["flash_bytes"] = mem["flash_bytes"]
    fig["ram_static_bytes"] = mem["ram_static_bytes"]
    fig["ccm_stack_reserved_bytes"] = mem["ccm_bytes"]
    fig["heap_linked"] = bool(mem["heap_symbols"])
    fig["heap_symbols"] = mem["heap_symbols"]
    fig["sections"] = {k: v["bytes"] for k, v in mem["sections"].items()}
    mods = sorted(mem["modules"].items(), key=lambda kv: -kv[1]["flash"])
    fig["flash_by_module"] = {k: v["flash"] for k, v in mods[:15]}
    fig["ram_by_module"] = {k: v["ram"] for k, v in sorted(mem["modules"].items(), key=lambda kv: -kv[1]["ram"])[:10]
                            if v["ram"]}

    # 5. host speed
    rep = bench.suite_replay(seed, quick)
    fig["host_epochs_per_s"] = rep["host_epochs_per_s"]
    fig["host_realtime_factor"] = rep["host_realtime_factor"]
    fig["host_replay_scenario"] = rep["scenario"]
    cg = callgrind_per_epoch(sim, bench.scenario("demo", seed), BENCH_DIR / f"perf-callgrind-{seed}")
    if cg:
        fig.update(cg)
        fig["callgrind_scenario"] = "demo"
    return fig
