"""The one home of the compiler flags: the bundle's README and build files, the
footprint, the FMUs, the harness's shared libraries, the QEMU firmware and the tests
all take theirs from here."""

from __future__ import annotations

STRICT = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-Wdouble-promotion", "-Wfloat-conversion")
ARM_CC = "arm-none-eabi-gcc"
ARM_TARGET = ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16")
ARM = (*ARM_TARGET, "-O2")
HOST_SHARED = ("-O2", "-fPIC")
SECTIONS = ("-ffunction-sections", "-fdata-sections")
# A bare-metal Cortex-M link without a board support package: newlib-nano with the system calls as
# stubs (the bundle README, the CMake toolchain file and the consumer test).
BARE_METAL_LINK = ("--specs=nano.specs", "--specs=nosys.specs")

STRICT_FLAGS = " ".join(STRICT)
ARM_FLAGS = " ".join(ARM)
# The FMUs compile FMPy's FMI 2.0 headers beside the bundle: strict warnings, not -Wpedantic.
FMU = ("-std=c99", "-O2", "-fPIC", "-shared", "-Wall", "-Wextra", "-Werror")
# The QEMU test image links newlib's semihosting startup: strict warnings without -Wpedantic.
FIRMWARE_WARN = ("-Wall", "-Wextra", "-Werror", "-Wdouble-promotion")
