/* A model header that declares 29 inputs (tests/test_firmware_example.py: a table with fewer columns is refused). */
#define WIDE_N_IN 29
