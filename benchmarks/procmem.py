"""Process memory probes shared by the benchmarks (Linux /proc; harmless elsewhere)."""

from __future__ import annotations


def _field_gb(path: str, key: str, missing: float) -> float:
    """The ``key:`` field (kB) of a /proc file in GB, ``missing`` where there is none."""
    try:
        with open(path) as f:
            for line in f:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) * 1024 / 1e9
    except OSError:
        pass
    return missing


def status_gb(key: str) -> float:
    """A /proc/self/status memory field (VmRSS, VmHWM) in GB (nan off Linux)."""
    return _field_gb("/proc/self/status", key, float("nan"))


def meminfo_gb(key: str) -> float:
    """A /proc/meminfo field (MemAvailable: what the other jobs leave) in GB (inf off Linux)."""
    return _field_gb("/proc/meminfo", key, float("inf"))


def reset_peak() -> None:
    """Reset the process's resident high-water mark (Linux >= 4.0; else a no-op)."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
    except OSError:
        pass
