add_subdirectory(dservo)
