#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Makes the journal fuzz target's hostile seed (docs/testing.md, "Fuzzing"): a journal corpus
input (option byte, then journal.bin) with a region of FAKES fake record headers inserted after
its first record, each "ISJR" (every seventh "ISJ2") claiming a record up to the end of the
file with a wrong CRC (issue 18: the scan's resynchronisation CRC-checked every fake's claimed
record, quadratic in the region). The option byte is set to 0 so the target keeps the CRCs.

Usage: tools/make_hostile_journal.py tests/fuzz/corpus/journal/store0 OUT [FAKES]
"""
import struct
import sys


def first_record_end(journal: bytes) -> int:
    two = journal[:4] == b"ISJ2"
    header = 32 if two else 28
    lengths = struct.unpack_from("<4I" if two else "<3I", journal, 12)
    return header + sum(lengths)


def main() -> int:
    source, out = sys.argv[1], sys.argv[2]
    fakes = int(sys.argv[3]) if len(sys.argv) > 3 else 1000
    data = open(source, "rb").read()
    journal = data[1:]
    cut = first_record_end(journal)
    kinds = [i % 7 == 3 for i in range(fakes)]
    total = len(journal) + sum(32 if two else 28 for two in kinds)
    region = bytearray()
    for two in kinds:
        header = 32 if two else 28
        at = cut + len(region)
        fake = bytearray(header)
        fake[0:4] = b"ISJ2" if two else b"ISJR"
        struct.pack_into("<qI", fake, 4, 7, total - at - header)
        struct.pack_into("<I", fake, header - 4, 0xDEADBEEF)
        region += fake
    with open(out, "wb") as f:
        f.write(b"\x00" + journal[:cut] + bytes(region) + journal[cut:])
    return 0


if __name__ == "__main__":
    sys.exit(main())
