/* A test-only stand-in for Windows' bcryptprimitives.dll, which Wine 8 lacks: Rust's std
 * (in every FMU's win64 DLL and in any Rust .exe) imports ProcessPrng from it. Windows 10
 * and later have the real one; this file is built by tests/windows.rs into the directory of
 * the test driver and is never shipped in an FMU. ProcessPrng fills the buffer from
 * RtlGenRandom (advapi32's SystemFunction036), which Wine has. */
#include <windows.h>

BOOLEAN WINAPI SystemFunction036(PVOID buffer, ULONG length);

__declspec(dllexport) BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T length)
{
    while (length > 0) {
        ULONG n = length > 0x40000000 ? 0x40000000 : (ULONG)length;
        if (!SystemFunction036(data, n))
            return FALSE;
        data += n;
        length -= n;
    }
    return TRUE;
}
