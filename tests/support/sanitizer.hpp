// Test support: whether this build runs under AddressSanitizer (the asan preset: -O1 with
// ASan + UBSan), for the tests that need an optimized build to keep real time.
#pragma once

namespace dservo::test {

#if defined(__SANITIZE_ADDRESS__)
inline constexpr bool kAddressSanitizer = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
inline constexpr bool kAddressSanitizer = true;
#else
inline constexpr bool kAddressSanitizer = false;
#endif
#else
inline constexpr bool kAddressSanitizer = false;
#endif

}  // namespace dservo::test
