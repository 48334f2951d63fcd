fn main() {
    xtask::cli_main();
}
