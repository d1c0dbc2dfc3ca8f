// The bearer token of a scalestaind that requires one (http.tokens_file): given in the URL fragment
// (#token=..., which browsers never send to the server), or typed in when the server answers 401. It is
// kept in sessionStorage (this tab only, gone when it closes) and taken out of the address bar at once, so
// it ends up in neither shared links nor the history.

const KEY = 'scalestain.token'

// Moves a #token=... of the page's URL into sessionStorage.
export function adoptFragmentToken() {
  const fragment = new URLSearchParams(location.hash.slice(1))
  const token = fragment.get('token')
  if (!token) return
  sessionStorage.setItem(KEY, token)
  fragment.delete('token')
  const rest = fragment.toString()
  history.replaceState(null, '', location.pathname + location.search + (rest ? '#' + rest : ''))
}

// `headers` with Authorization: Bearer when a token is known.
export function withToken(headers) {
  const token = sessionStorage.getItem(KEY)
  return token ? { ...headers, Authorization: `Bearer ${token}` } : headers
}

// Asks the user for a token after a 401; true when one was given (the request is worth repeating).
export function askToken() {
  const token = (window.prompt('This scalestaind requires an access token (role viewer):') || '').trim()
  if (!token) return false
  sessionStorage.setItem(KEY, token)
  return true
}
