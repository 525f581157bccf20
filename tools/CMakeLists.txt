add_subdirectory(supervisor)
add_subdirectory(dservo)
