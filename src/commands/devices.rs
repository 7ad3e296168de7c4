//! `iterdiayn-gpu devices`: the CPU and every GPU adapter this machine offers.

use crate::error::Result;

/// `iterdiayn-gpu devices`.
pub fn devices() -> Result<()> {
    println!("name\tbackend\ttype");
    for line in crate::device::describe() {
        println!("{line}");
    }
    Ok(())
}
