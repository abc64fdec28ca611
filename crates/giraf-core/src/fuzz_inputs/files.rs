//! A folder of files as one fuzz input: the readers of folders (ParaHome sequences, corpora)
//! get their files from bytes the fuzzer can mutate. The layout is deliberately simple so that
//! mutations land in file contents more often than in framing: repeated
//! `[name length: u8][name][data length: u32 LE][data]`; a truncated entry ends the list.

/// Named files unpacked from one input (later entries of the same name win).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Files {
    entries: Vec<(String, Vec<u8>)>,
}

impl Files {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn add(&mut self, name: &str, data: Vec<u8>) -> &mut Self {
        assert!(name.len() <= u8::MAX as usize, "file names in a fuzz input are ≤ 255 bytes");
        self.entries.retain(|(n, _)| n != name);
        self.entries.push((name.to_string(), data));
        self
    }

    /// Never fails: whatever cannot be read as an entry ends the list.
    pub fn unpack(mut bytes: &[u8]) -> Self {
        let mut files = Files::new();
        while let Some((&n, rest)) = bytes.split_first() {
            let n = n as usize;
            if rest.len() < n + 4 {
                break;
            }
            let Ok(name) = std::str::from_utf8(&rest[..n]) else { break };
            let len = u32::from_le_bytes(rest[n..n + 4].try_into().expect("4 bytes")) as usize;
            let data = &rest[n + 4..];
            let take = len.min(data.len());
            files.add(name, data[..take].to_vec());
            bytes = &data[take..];
        }
        files
    }

    pub fn pack(&self) -> Vec<u8> {
        let mut out = Vec::new();
        for (name, data) in &self.entries {
            out.push(name.len() as u8);
            out.extend_from_slice(name.as_bytes());
            out.extend_from_slice(&(data.len() as u32).to_le_bytes());
            out.extend_from_slice(data);
        }
        out
    }

    pub fn get(&self, name: &str) -> Option<&[u8]> {
        self.entries.iter().find(|(n, _)| n == name).map(|(_, d)| d.as_slice())
    }

    pub fn iter(&self) -> impl Iterator<Item = (&str, &[u8])> {
        self.entries.iter().map(|(n, d)| (n.as_str(), d.as_slice()))
    }
}
