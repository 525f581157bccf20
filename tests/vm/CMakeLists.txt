# vm tier: the socketcan backend against a real kernel CAN stack, in a qemu guest with vcan
# (tests/vm/vcan-vm.sh). The test binary is not registered on the host, where AF_CAN is absent:
# one CTest test boots the guest and runs it there. Without qemu or the prepared kernel it fails
# and says to run `tests/vm/vcan-vm.sh --setup`.
add_executable(hal_socketcan_tests hal_socketcan_test.cpp)
target_link_libraries(hal_socketcan_tests PRIVATE dservo_hal GTest::gtest_main dservo_warnings)

if(DSERVO_VM_TESTS)
  add_test(NAME VcanVmRunsSocketCanBackendTests
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/vcan-vm.sh -r ${CMAKE_BINARY_DIR}
                   $<TARGET_FILE:hal_socketcan_tests> --gtest_filter=SocketCan*)
  set_tests_properties(VcanVmRunsSocketCanBackendTests PROPERTIES LABELS vm TIMEOUT 600)
endif()
