/* The smallest program: probes whether a toolchain option (e.g. the sanitizers) builds and runs. */
int main(void)
{
    return 0;
}
