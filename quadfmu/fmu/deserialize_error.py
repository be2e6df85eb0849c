"""Let fmi2DeSerializeFMUstate answer fmi2Error in pythonfmu 0.7.0's Linux binary.

As shipped, the wrapper's fmi2DeSerializeFMUstate answers fmi2OK whatever the bytes: it calls the
class's static `_fmu_state_from_bytes` (which has no instance to log through), stores what it
returns as the state and returns fmi2OK. Its only other answer, fmi2Fatal, comes from a Python
exception, after which the wrapper has released the instance's Python objects. Two changes to
the machine code make a refusal an fmi2Error with the reason logged, the instance intact:

1. `PySlaveInstance::DeSerializeFMUstate` calls `_fmu_state_from_bytes` on the instance
   (pInstance_, at offset 0x70 of PySlaveInstance) instead of the class (pClass_, 0x68): one
   displacement byte. adapter.TableSlave gives each instance a method of that name that logs why
   the bytes are not one of its states and returns None, and the wrapper passes the instance's
   log to the host before it returns.
2. `fmi2DeSerializeFMUstate` returns fmi2Error when that state is None. The virtual call stays
   at its address (exception unwinding and the landing pad are unchanged); the prologue keeps the
   state pointer on the stack instead of a redundant `xor eax, eax`, and after the call a jump
   through the function's alignment padding reaches 28 bytes appended to the executable segment
   (in the zero padding before its page end; the segment's size grows to cover them): load the
   state, compare it with &_Py_NoneStruct from the GOT, set eax to fmi2Error or fmi2OK, and jump
   back to the function's epilogue, stack-protector check included.

Only the exact bytes of pythonfmu 0.7.0's build are patched; a repaired binary is returned
unchanged; anything else raises UnknownBinary.
"""

from __future__ import annotations

import struct

from .exit_hook import UnknownBinary, section_headers, symbol_location

DESERIALIZE = b"fmi2DeSerializeFMUstate"
DECODER_CALL = (b"_ZNSt17_Function_handlerIFv16PyGILState_STATEEZN15PySlaveInstance19DeSerializeFMUstateEPKcmRPvE"
                b"UlS0_E_E9_M_invokeERKSt9_Any_dataOS0_")  # the lambda inside PySlaveInstance::DeSerializeFMUstate
NONE = b"_Py_NoneStruct"
FMI2_ERROR = 3

# fmi2DeSerializeFMUstate as shipped, with the 8 bytes of padding after it (0x60 bytes).
SHIPPED = bytes.fromhex(
    "f30f1efa415455534889fb4883ec30488b7f1064488b042528000000488944242831c0488b07ff9098000000"
    "31c0488b54242864482b14252800000075094883c4305b5d415cc3e844c4fffff30f1efa4889c7e9e3e1ffff"
    "0f1f840000000000")
PROLOGUE = bytes.fromhex(  # up to the virtual call at +0x26, which stays where it is
    "f30f1efa41545553"  # endbr64; push r12; push rbp; push rbx
    "4889fb"  # mov rbx, rdi (the component)
    "4883ec28"  # sub rsp, 0x28
    "51"  # push rcx: the fmi2FMUstate* at [rsp]; the frame is 0x30 as before, the canary at [rsp+0x28]
    "488b7f10"  # mov rdi, [rdi+0x10] (the slave)
    "64488b042528000000"  # mov rax, fs:0x28
    "4889442428"  # mov [rsp+0x28], rax
    "488b07"  # mov rax, [rdi]
    "90")  # nop
CALL_END, PADDING, EPILOGUE = 0x2C, 0x58, 0x2E  # offsets in the function
# The shipped `mov rdi, [rax+0x68]` (pClass_) and what precedes it, in the decoder-call lambda.
DECODER_SITE, DECODER_BYTES = 0x44, bytes.fromhex("488b034889e9488d15b25b0000488d35af5b0000488b7868")
CAVE_SIZE = 0x1C


def _program_headers(elf: bytes) -> list[tuple[int, tuple]]:
    phoff, = struct.unpack_from("<Q", elf, 0x20)
    phentsize, phnum = struct.unpack_from("<HH", elf, 0x36)
    return [(phoff + i * phentsize, struct.unpack_from("<IIQQQQQQ", elf, phoff + i * phentsize)) for i in range(phnum)]


def _segment_of(elf: bytes, at: int) -> tuple[int, tuple]:
    """(header offset, header) of the executable PT_LOAD segment holding file offset `at`."""
    for header_at, header in _program_headers(elf):
        kind, flags, offset, _, _, filesz, _, _ = header
        if kind == 1 and flags & 1 and offset <= at < offset + filesz:
            return header_at, header
    raise UnknownBinary("fmi2DeSerializeFMUstate is in no executable segment")


def _got_slot(elf: bytes, name: bytes) -> int:
    """Address of the GOT slot the dynamic linker fills with a data symbol's address (GLOB_DAT)."""
    sections = section_headers(elf)
    dynsym = next((s for s in sections if s[0] == 11), None)  # SHT_DYNSYM
    if dynsym is None:
        raise UnknownBinary("no dynamic symbol table")
    _, _, offset, size, link, entsize = dynsym
    strtab = sections[link][2]
    index = None
    for i, at in enumerate(range(offset, offset + size, entsize)):
        start = strtab + struct.unpack_from("<I", elf, at)[0]
        if elf[start:elf.index(b"\0", start)] == name:
            index = i
            break
    for kind, _, rel_offset, rel_size, _, rel_entsize in sections:
        if kind != 4 or index is None:  # SHT_RELA
            continue
        for at in range(rel_offset, rel_offset + rel_size, rel_entsize):
            r_offset, r_info, _ = struct.unpack_from("<QQq", elf, at)
            if r_info >> 32 == index and r_info & 0xFFFFFFFF == 6:  # R_X86_64_GLOB_DAT
                return r_offset
    raise UnknownBinary(f"no GOT slot for {name.decode()}")


def _rel32(source_end: int, target: int) -> bytes:
    return struct.pack("<i", target - source_end)


def with_deserialize_error(library: bytes) -> bytes:
    """The library with fmi2DeSerializeFMUstate answering fmi2Error for a state decoded as None.
    Already repaired: returned unchanged."""
    address, at = symbol_location(library, DESERIALIZE)
    decoder_address, decoder_at = symbol_location(library, DECODER_CALL)
    site = library[decoder_at + DECODER_SITE:decoder_at + DECODER_SITE + len(DECODER_BYTES)]
    body = library[at:at + len(SHIPPED)]
    if body[:len(PROLOGUE)] == PROLOGUE and site[-1] == 0x70:
        return library  # repaired before
    if body != SHIPPED or site != DECODER_BYTES:
        raise UnknownBinary("fmi2DeSerializeFMUstate or its decoder call is not pythonfmu 0.7.0's")
    # The executable segment that holds the function: the cave goes right after its end, 16-aligned.
    header_at, (_, _, offset, vaddr, _, filesz, memsz, align) = _segment_of(library, at)
    cave_at = offset + filesz + (-(offset + filesz) % 16)
    cave_end = cave_at + CAVE_SIZE
    if memsz != filesz or cave_end > offset + filesz + (-(offset + filesz) % align) \
            or any(library[offset + filesz:cave_end]):
        raise UnknownBinary("no free room after the executable segment")
    cave_address = vaddr + (cave_at - offset)
    none_slot = _got_slot(library, NONE)
    cave = (bytes.fromhex("488b1424"  # mov rdx, [rsp]: the fmi2FMUstate*
                          "488b12"  # mov rdx, [rdx]: the state the slave returned
                          "31c0"  # xor eax, eax: fmi2OK
                          "483b15") + _rel32(cave_address + 0x10, none_slot)  # cmp rdx, [&_Py_NoneStruct]
            + bytes.fromhex("7505")  # jne: keep fmi2OK
            + b"\xb8" + struct.pack("<I", FMI2_ERROR)  # mov eax, fmi2Error
            + b"\xe9" + _rel32(cave_address + CAVE_SIZE, address + EPILOGUE))  # jmp to the epilogue
    assert len(cave) == CAVE_SIZE
    function = (PROLOGUE + SHIPPED[len(PROLOGUE):CALL_END]
                + b"\xeb" + bytes([PADDING - (CALL_END + 2)])  # jmp short to the padding
                + SHIPPED[CALL_END + 2:PADDING]
                + b"\xe9" + _rel32(address + PADDING + 5, cave_address) + bytes.fromhex("0f1f00"))  # jmp cave; nop
    assert len(function) == len(SHIPPED)
    out = bytearray(library)
    out[at:at + len(SHIPPED)] = function
    out[decoder_at + DECODER_SITE + len(DECODER_BYTES) - 1] = 0x70  # mov rdi, [rax+0x70]: pInstance_
    out[cave_at:cave_end] = cave
    grown = cave_end - offset
    struct.pack_into("<QQ", out, header_at + 32, grown, grown)  # p_filesz, p_memsz
    return bytes(out)
