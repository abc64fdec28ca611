//! The smallest use of `tokenizers` the page would make: load a tokenizer.json from bytes and
//! encode one sentence to ids (what text::tokenizer does with MiniLM's vocabulary).
use tokenizers::Tokenizer;

static mut BUF: [u8; 1 << 16] = [0; 1 << 16];

#[no_mangle]
pub extern "C" fn buf() -> *mut u8 {
    core::ptr::addr_of_mut!(BUF) as *mut u8
}

#[no_mangle]
pub extern "C" fn encode(json_len: usize, text_len: usize) -> u32 {
    let b = unsafe { &*core::ptr::addr_of!(BUF) };
    let Ok(t) = Tokenizer::from_bytes(&b[..json_len]) else { return 0 };
    let text = core::str::from_utf8(&b[json_len..json_len + text_len]).unwrap_or("");
    t.encode(text, true).map(|e| e.get_ids().iter().sum()).unwrap_or(0)
}
