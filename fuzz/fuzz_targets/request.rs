//! The socket's request parser on arbitrary bytes: it must answer Ok or a RequestError, and an
//! error must serialize as a protocol line.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    match camscroll::protocol::parse_command(data) {
        Ok(cmd) => {
            // Whatever parses serializes back and parses to the same command.
            let line = serde_json::to_string(&cmd).expect("commands serialize");
            assert_eq!(camscroll::protocol::parse_command(line.as_bytes()).as_ref(), Ok(&cmd));
        }
        Err(e) => {
            let line = e.to_message().to_line();
            assert!(line.ends_with('\n') && !line[..line.len() - 1].contains('\n'));
        }
    }
});
