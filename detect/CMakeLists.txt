add_library(starcal_detect INTERFACE)
