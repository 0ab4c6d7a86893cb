/* strcmp in a few bytes (hal/stm32f303/strcmp_small.c): the sign of the first differing byte,
 * compared as unsigned char, as ISO C's strcmp. */
#ifndef IBB_STM32F303_STRCMP_SMALL_H
#define IBB_STM32F303_STRCMP_SMALL_H

#ifdef __cplusplus
extern "C" {
#endif

int ibb_strcmp_small(const char *a, const char *b);
#ifdef IBB_STRCMP_SMALL_IS_STRCMP
int strcmp(const char *a, const char *b);
#endif

#ifdef __cplusplus
}
#endif
#endif
