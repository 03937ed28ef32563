//! Files that lie about their lengths — crafted, or damaged on disk — are read to an error: no
//! panic, and no buffer allocated from a length field past the reader's limit.

const MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// One MCAP record: opcode, little-endian length, body.
fn record(opcode: u8, body: &[u8]) -> Vec<u8> {
    let mut out = vec![opcode];
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(body);
    out
}

/// The magic and a Header record (empty profile, library "crafted"), then `records`.
fn file(records: &[Vec<u8>]) -> Vec<u8> {
    let mut header = 0u32.to_le_bytes().to_vec();
    header.extend_from_slice(&7u32.to_le_bytes());
    header.extend_from_slice(b"crafted");
    let mut out = MAGIC.to_vec();
    out.extend(record(0x01, &header));
    for r in records {
        out.extend_from_slice(r);
    }
    out
}

#[test]
fn an_attachment_without_room_for_its_crc_is_an_error_not_a_panic() {
    // Log time, create time, empty name and media type, data length 0: 32 bytes, no CRC.
    let body = [0u8; 32];
    let bytes = file(&[record(0x09, &body)]);
    let read = std::panic::catch_unwind(|| recorder::read(&bytes));
    let read = read.expect("no panic");
    assert!(read.is_err() || read.is_ok_and(|c| c.cut), "refused or cut");
}

#[test]
fn a_chunk_whose_compression_name_claims_four_gigabytes_is_refused_before_it_is_allocated() {
    let mut body = Vec::new();
    body.extend_from_slice(&0u64.to_le_bytes()); // message start time
    body.extend_from_slice(&0u64.to_le_bytes()); // message end time
    body.extend_from_slice(&0u64.to_le_bytes()); // uncompressed size
    body.extend_from_slice(&0u32.to_le_bytes()); // uncompressed CRC
    body.extend_from_slice(&u32::MAX.to_le_bytes()); // the compression name's length
    body.extend_from_slice(&[0; 8]); // what a reader loads before it reads that length
    let bytes = file(&[record(0x06, &body)]);
    let error = recorder::read(&bytes).expect_err("refused");
    assert!(error.to_string().contains("past the"), "{error}");
}

/// A little-endian u32 length and the bytes of `text`.
fn string(text: &str) -> Vec<u8> {
    let mut out = u32::try_from(text.len())
        .expect("a short string")
        .to_le_bytes()
        .to_vec();
    out.extend_from_slice(text.as_bytes());
    out
}

#[test]
fn a_record_channel_with_another_schema_is_refused_by_name_not_decoded_as_garbage() {
    let mut schema = 1u16.to_le_bytes().to_vec();
    schema.extend(string("other_msgs/msg/Thing"));
    schema.extend(string("ros2msg"));
    schema.extend(string("float64 x\n"));
    let mut channel = 1u16.to_le_bytes().to_vec();
    channel.extend_from_slice(&1u16.to_le_bytes());
    channel.extend(string("/beeline/record"));
    channel.extend(string("cdr"));
    channel.extend_from_slice(&0u32.to_le_bytes()); // no metadata
    let bytes = file(&[record(0x03, &schema), record(0x04, &channel)]);
    let error = recorder::read(&bytes).expect_err("refused");
    let text = error.to_string();
    assert!(
        text.contains("other_msgs/msg/Thing") && text.contains("beeline_msgs/msg/Record"),
        "{text}"
    );
}
