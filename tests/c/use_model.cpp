// A C++ caller of a generated model named tk_cpp (5 inputs): its header must parse as C++11
// (tests/test_emit_c.py).
#include "tk_cpp.h"
int main()
{
    float x[5] = {0}, y[2];
    return tk_cpp_f32(x, y);
}
