# The test support headers' own contracts (what the tests built on them rely on), label unit.
dservo_add_test(test_support_tests unit SOURCES csv_test.cpp run_command_test.cpp)
