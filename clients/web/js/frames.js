// Frames for one view: at most one request outstanding, the newest wanted frame next, and no
// frame ever drawn over a newer one.
//
// Every wanted frame gets a sequence number. A new wish replaces the one waiting (newest
// wins); it goes out when the request in flight ends. A full frame still in flight when a
// newer frame is wanted is aborted (it would be stale on arrival, and full frames are the slow
// ones); a preview in flight is let finish, since previews are cheap and aborting them under a
// steady drag would starve the view. Frames decode asynchronously, so a frame is drawn only if
// its sequence number is above the one on screen: a slow decode of an older frame never
// replaces a newer one.
export class FrameScheduler {
  // render(scene, {signal, deadlineMs}) -> {blob, headers}; draw(bitmap, wish, headers);
  // onError(error, wish); onBusy(busy).
  constructor({ render, draw, onError, onBusy = () => {} }) {
    this.render = render;
    this.draw = draw;
    this.onError = onError;
    this.onBusy = onBusy;
    this.seq = 0;
    this.drawnSeq = 0;
    this.drawnKey = '';
    this.wanted = null;
    this.inflight = null;
    this.retryTimer = 0;
  }

  // kind: 'preview' | 'full'. key: a string that identifies the scene (same key, same frame).
  want(scene, kind, key) {
    clearTimeout(this.retryTimer);
    // The frame on screen (or on its way) is this one already: nothing to ask for.
    if (kind === 'full' && key === this.drawnKey && this.drawnKind === 'full' && !this.inflight) {
      this.wanted = null;
      return this.drawnSeq;
    }
    if (this.inflight && !this.inflight.aborted && this.inflight.key === key &&
        this.inflight.kind === kind) {
      this.wanted = null;
      return this.inflight.seq;
    }
    this.wanted = { seq: ++this.seq, scene, kind, key, attempt: 0 };
    this.pump();
    return this.seq;
  }

  pump() {
    const w = this.wanted;
    if (!w) return;
    if (this.inflight) {
      if (this.inflight.kind === 'full' && w.seq > this.inflight.seq && !this.inflight.aborted) {
        this.inflight.aborted = true;
        this.inflight.controller.abort();
      }
      return;  // the request in flight ends (or aborts) and pumps again
    }
    this.wanted = null;
    this.send(w);
  }

  async send(w) {
    const controller = new AbortController();
    const flight = { ...w, controller };
    this.inflight = flight;
    this.onBusy(true);
    let result = null, failure = null;
    try {
      // A preview that waited this long in the daemon's queue is no use any more.
      result = await this.render(w.scene, {
        signal: controller.signal, deadlineMs: w.kind === 'preview' ? 4000 : undefined,
      });
    } catch (e) {
      failure = e;
    }
    if (this.inflight === flight) this.inflight = null;
    this.onBusy(!!this.inflight || !!this.wanted);
    if (failure) {
      this.pump();
      if (failure.name === 'AbortError') return;
      // A newer frame is already on screen or wanted: this one's error no longer matters.
      if (w.seq < this.drawnSeq || (this.wanted && this.wanted.seq > w.seq)) return;
      this.onError(failure, w);
      // A busy daemon (503) gets the full frame asked for again, a few times, a second apart.
      if (w.kind === 'full' && failure.status === 503 && w.attempt < 3 && !this.wanted) {
        this.retryTimer = setTimeout(() => {
          if (this.wanted || this.inflight || this.drawnSeq > w.seq) return;
          this.wanted = { ...w, attempt: w.attempt + 1 };
          this.pump();
        }, 1000);
      }
      return;
    }
    // The next wish goes out while this frame decodes.
    this.pump();
    let bitmap;
    try {
      bitmap = await createImageBitmap(result.blob);
    } catch (e) {
      if (w.seq > this.drawnSeq) this.onError(new Error('the frame could not be decoded: ' + e.message), w);
      return;
    }
    if (w.seq <= this.drawnSeq) {
      bitmap.close();
      return;
    }
    this.drawnSeq = w.seq;
    this.drawnKey = w.key;
    this.drawnKind = w.kind;
    this.draw(bitmap, w, result.headers);
    bitmap.close();
  }
}
