# A user's project on the installed package: cmake -S . -B build -DCMAKE_PREFIX_PATH=<install prefix>
cmake_minimum_required(VERSION 3.16)
project(twip_cmake_example LANGUAGES C)
find_package(twip REQUIRED)
add_executable(twip_cmake_example main.c)
target_link_libraries(twip_cmake_example PRIVATE twip::fw)
