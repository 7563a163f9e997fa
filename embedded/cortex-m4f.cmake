# CMake toolchain: Cortex-M4F (STM32F405, the Crazyflie 2.x) with Debian's gcc-arm-none-eabi
# and newlib-nano. Use: cmake -DCMAKE_TOOLCHAIN_FILE=embedded/cortex-m4f.cmake ...
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)
set(CMAKE_C_COMPILER arm-none-eabi-gcc)
set(CMAKE_CXX_COMPILER arm-none-eabi-g++)
set(CMAKE_ASM_COMPILER arm-none-eabi-gcc)
set(CMAKE_OBJCOPY arm-none-eabi-objcopy)
set(CMAKE_SIZE arm-none-eabi-size)
# No host libraries or headers; the compiler checks link a static library, not an image.
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)

set(MANREG_M4F_CPU_FLAGS "-mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard")
set(CMAKE_C_FLAGS_INIT "${MANREG_M4F_CPU_FLAGS} -ffunction-sections -fdata-sections")
# -fno-rtti always, -fno-exceptions by default: the control sources validate through the
# non-throwing factories (ConfigError). MANREG_M4F_NO_EXCEPTIONS=OFF builds with exceptions
# and the full newlib (the throwing constructors then throw instead of calling abort).
if(NOT DEFINED MANREG_M4F_NO_EXCEPTIONS)
  set(MANREG_M4F_NO_EXCEPTIONS ON)
endif()
set(CMAKE_CXX_FLAGS_INIT "${MANREG_M4F_CPU_FLAGS} -ffunction-sections -fdata-sections -fno-rtti -Wno-psabi")
if(MANREG_M4F_NO_EXCEPTIONS)
  string(APPEND CMAKE_CXX_FLAGS_INIT " -fno-exceptions")
endif()
set(CMAKE_ASM_FLAGS_INIT "${MANREG_M4F_CPU_FLAGS}")
# Cache entries: CMake appends its -O3 to the *_INIT values of a Generic system.
set(CMAKE_C_FLAGS_RELEASE "-O2 -DNDEBUG" CACHE STRING "")
set(CMAKE_CXX_FLAGS_RELEASE "-O2 -DNDEBUG" CACHE STRING "")
set(CMAKE_C_FLAGS_MINSIZEREL "-Os -DNDEBUG" CACHE STRING "")
set(CMAKE_CXX_FLAGS_MINSIZEREL "-Os -DNDEBUG" CACHE STRING "")
# No OS: the startup code provides the vectors, _sbrk and the semihosting calls. Debian's
# newlib-nano libstdc++ is built without exceptions (a throw calls abort): nano together with
# -fno-exceptions, the full newlib with exceptions.
set(MANREG_M4F_SPECS "--specs=nosys.specs")
if(MANREG_M4F_NO_EXCEPTIONS)
  set(MANREG_M4F_SPECS "--specs=nano.specs --specs=nosys.specs")
endif()
set(CMAKE_EXE_LINKER_FLAGS_INIT "${MANREG_M4F_CPU_FLAGS} ${MANREG_M4F_SPECS} -Wl,--gc-sections")
