"""Remove a use-after-free at process exit from pythonfmu 0.7.0's Linux binary.

The binary keeps its Python state in a static `std::shared_ptr` and also resets that pointer
from an ELF destructor, `onLibraryUnload`. glibc never unloads the library on dlclose (its
STB_GNU_UNIQUE symbols make it NODELETE), so both run at process exit, and in that order: the
shared_ptr's destructor frees the state, then `onLibraryUnload` assigns to the destroyed
pointer, decrementing a count in freed memory. valgrind shows the invalid read in every process
that loads quad.fmu and exits; now and then glibc aborts ("corrupted double-linked list").

The ELF destructor does nothing the shared_ptr's destructor does not already do (on exit, and on
a real unload __cxa_finalize runs it too), so the fix is to make it return at once: its body is
`endbr64; jmp finalizePythonInterpreter@plt`, and the jmp becomes `ret`.
"""

from __future__ import annotations

import struct

SYMBOL = b"_ZN12_GLOBAL__N_115onLibraryUnloadEv"  # (anonymous namespace)::onLibraryUnload()
ENDBR64 = bytes.fromhex("f30f1efa")
JMP_REL32 = 0xE9
RETURN = bytes.fromhex("c390909090")  # ret, then four nops where the jmp's operand was
SHT_SYMTAB = 2


class UnknownBinary(ValueError):
    """The library is not the pythonfmu build this repair was written for."""


def section_headers(elf: bytes) -> list[tuple[int, int, int, int, int, int]]:
    """(type, addr, offset, size, link, entsize) of every section header."""
    if elf[:4] != b"\x7fELF" or elf[4] != 2 or elf[5] != 1:
        raise UnknownBinary("not a little-endian 64-bit ELF file")
    shoff, = struct.unpack_from("<Q", elf, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", elf, 0x3A)
    headers = []
    for i in range(shnum):
        fields = struct.unpack_from("<IIQQQQIIQQ", elf, shoff + i * shentsize)
        _, kind, _, addr, offset, size, link, _, _, entsize = fields
        headers.append((kind, addr, offset, size, link, entsize))
    return headers


def symbol_location(elf: bytes, name: bytes) -> tuple[int, int]:
    """(address, file offset) of a symbol's code, from the static symbol table."""
    sections = section_headers(elf)
    for kind, _, offset, size, link, entsize in sections:
        if kind != SHT_SYMTAB:
            continue
        strtab_offset = sections[link][2]
        for at in range(offset, offset + size, entsize):
            st_name, _, _, shndx, value, _ = struct.unpack_from("<IBBHQQ", elf, at)
            start = strtab_offset + st_name
            if elf[start:elf.index(b"\0", start)] == name:
                _, section_addr, section_offset, _, _, _ = sections[shndx]
                return value, value - section_addr + section_offset
    raise UnknownBinary(f"no symbol {name.decode()} (a stripped or different pythonfmu build)")


def without_exit_hook(library: bytes) -> bytes:
    """The library with onLibraryUnload returning at once. Already repaired: returned unchanged."""
    _, at = symbol_location(library, SYMBOL)
    body = library[at:at + 9]
    if body == ENDBR64 + RETURN:
        return library
    if body[:4] != ENDBR64 or body[4] != JMP_REL32:
        raise UnknownBinary(f"onLibraryUnload starts with {body.hex()}, not endbr64; jmp")
    return library[:at + 4] + RETURN + library[at + 9:]


def is_linux_library(member: str) -> bool:
    """Whether an FMU archive member is a Linux binary of the FMU."""
    return member.startswith("binaries/linux") and member.endswith(".so")
