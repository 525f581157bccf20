# Unit tests of firmware/buslink: the lockstep rules, the SYNC clock, the acceptance lists and
# the one frame bridge (label unit).
dservo_add_test(dservo_buslink_tests unit
  SOURCES lockstep_test.cpp sync_clock_test.cpp frame_bridge_test.cpp
  LIBS dservo_buslink dservo_buslink_hal)
