/* Compiled with one compiler option to learn whether the toolchain accepts it (fwcheck._supports). */
int probe_flag(void);
int probe_flag(void)
{
    return 0;
}
