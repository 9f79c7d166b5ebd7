#!/usr/bin/python3
"""Which OpenBLAS a process runs: "<version and build>|<core type>" (its openblas_get_config and
openblas_get_corename, so the core type is the one OPENBLAS_CORETYPE or its detection picked).

Usage: /usr/bin/python3 benchmarks/peer/openblas_info.py [library, default libopenblas.so.0]
"""
import ctypes
import sys


def describe(library="libopenblas.so.0"):
    lib = ctypes.CDLL(library)
    lib.openblas_get_config.restype = lib.openblas_get_corename.restype = ctypes.c_char_p
    return "%s|%s" % (lib.openblas_get_config().decode().strip(), lib.openblas_get_corename().decode())


if __name__ == "__main__":
    print(describe(*sys.argv[1:2]))
